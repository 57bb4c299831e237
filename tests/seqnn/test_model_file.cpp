// The model file: a round trip keeps every prediction bit for bit, and each refusal (missing
// file, another magic or version, truncation, corruption, unexpected input names) names the
// file and the reason.
#include "seqnn_support.hpp"

#include <vita_seqnn/model_file.hpp>

#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

using namespace vita::seqnn;
using seqnn_test::arch;

namespace {

std::vector<std::string> feature_names(const std::string& prefix, int n) {
  std::vector<std::string> v;
  for (int i = 0; i < n; ++i) v.push_back(prefix + std::to_string(i));
  return v;
}

Network named(const Architecture& a, std::uint64_t seed, const std::string& prefix) {
  Network net(a, seed);
  net.set_inputs(feature_names(prefix, a.inputs));
  Rng rng(seed + 100);
  net.set_normalisation(seqnn_test::random_matrix(rng, 1, a.inputs),
                        (seqnn_test::random_matrix(rng, 1, a.inputs).array().abs() + 0.1).matrix());
  return net;
}

Model two_networks() {
  Model m;
  m.networks.push_back({"audio", named(arch("bilstm", 25, 8, 2, 0.2), 1, "audio_")});
  m.networks.push_back({"face", named(arch("gru", 35, 6, 1), 2, "AU")});
  m.metadata = {{"fusion", "late"}, {"window_s", 10}, {"threshold", 0.7}};
  return m;
}

std::string read_bytes(const std::filesystem::path& f) {
  std::ifstream in(f, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void write_bytes(const std::filesystem::path& f, const std::string& bytes) {
  std::ofstream(f, std::ios::binary | std::ios::trunc) << bytes;
}

}  // namespace

TEST_CASE("seqnn model file: a round trip gives identical networks and predictions") {
  vita::test::TempDir dir;
  const Model m = two_networks();
  const auto file = dir / "rupture.vitaseq";
  save_model(file, m);
  const Model back = load_model(file);
  REQUIRE(back.networks.size() == 2);
  CHECK(back.metadata == m.metadata);
  Rng rng(5);
  for (std::size_t k = 0; k < 2; ++k) {
    const Network& a = m.networks[k].network;
    const Network& b = back.networks[k].network;
    CHECK(back.networks[k].name == m.networks[k].name);
    CHECK(model_name(b.architecture()) == model_name(a.architecture()));
    CHECK(b.architecture().hidden == a.architecture().hidden);
    CHECK(b.architecture().layers == a.architecture().layers);
    CHECK(b.architecture().dropout == a.architecture().dropout);
    CHECK(b.inputs() == a.inputs());
    CHECK(b.mean() == a.mean());
    CHECK(b.sd() == a.sd());
    CHECK(b.parameters() == a.parameters());
    for (int i = 0; i < 5; ++i) {
      const Sequence s = seqnn_test::random_matrix(rng, 10, a.architecture().inputs, 3.0);
      CHECK(b.predict(s) == a.predict(s));
    }
  }
  CHECK(&back.network("face") == &back.networks[1].network);
  CHECK_THROWS_WITH(back.network("early"), Catch::Contains("early") && Catch::Contains("audio, face"));
  // The expected names are accepted when they are the file's.
  CHECK_NOTHROW(load_model(file, {{"audio", feature_names("audio_", 25)}, {"face", feature_names("AU", 35)}}));
}

TEST_CASE("seqnn model file: written atomically (the old file replaced and no temporary left)") {
  vita::test::TempDir dir;
  const auto file = dir / "m.vitaseq";
  Model m = two_networks();
  save_model(file, m);
  m.metadata["threshold"] = 0.9;
  save_model(file, m);
  CHECK(load_model(file).metadata["threshold"] == 0.9);
  int entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++entries;
  CHECK(entries == 1);
  CHECK_THROWS_WITH(save_model(dir / "missing" / "m.vitaseq", m), Catch::Contains("missing/m.vitaseq"));
}

TEST_CASE("seqnn model file: save refuses what it could not load back") {
  vita::test::TempDir dir;
  Model m = two_networks();
  Model unnamed = m;
  unnamed.networks[0].network.set_inputs({});
  CHECK_THROWS_WITH(save_model(dir / "a", unnamed), Catch::Contains("audio") && Catch::Contains("input names"));
  Model twice = m;
  twice.networks[1].name = "audio";
  CHECK_THROWS_WITH(save_model(dir / "b", twice), Catch::Contains("twice"));
  Model array_metadata = m;
  array_metadata.metadata = nlohmann::json::array();
  CHECK_THROWS_WITH(save_model(dir / "c", array_metadata), Catch::Contains("metadata"));
  CHECK_THROWS(m.networks[0].network.set_inputs({"only one"}));
}

TEST_CASE("seqnn model file: refusals name the file and the reason") {
  vita::test::TempDir dir;
  const auto file = dir / "good.vitaseq";
  save_model(file, two_networks());
  const std::string bytes = read_bytes(file);
  const auto bad = dir / "bad.vitaseq";
  auto refused = [&](const std::string& content) -> std::string {
    write_bytes(bad, content);
    try {
      load_model(bad);
    } catch (const ModelFileError& e) {
      return e.what();
    }
    return "(loaded)";
  };
  const std::string name = bad.string();

  SECTION("missing") {
    const auto missing = dir / "none.vitaseq";
    CHECK_THROWS_WITH(load_model(missing), Catch::StartsWith(missing.string()) && Catch::Contains("cannot open"));
  }
  SECTION("another magic") {
    std::string b = bytes;
    b[0] = 'X';
    CHECK_THAT(refused(b), Catch::StartsWith(name) && Catch::Contains("not a vita-seqnn model file"));
    CHECK_THAT(refused("{\"json\": true}"), Catch::StartsWith(name) && Catch::Contains("not a vita-seqnn model file"));
  }
  SECTION("another format version") {
    std::string b = bytes;
    b[8] = 2;  // the little-endian version right after the magic
    CHECK_THAT(refused(b),
               Catch::StartsWith(name) && Catch::Contains("format version 2") && Catch::Contains("reads version 1"));
  }
  SECTION("truncated anywhere") {
    for (std::size_t keep : {std::size_t{0}, std::size_t{5}, std::size_t{12}, std::size_t{30}, bytes.size() / 2,
                             bytes.size() - 9, bytes.size() - 1}) {
      INFO("kept " << keep << " of " << bytes.size() << " bytes");
      const std::string why = refused(bytes.substr(0, keep));
      CHECK_THAT(why, Catch::StartsWith(name));
      CHECK_THAT(why, Catch::Contains("truncated") || Catch::Contains("not a vita-seqnn model file"));
    }
    CHECK_THAT(refused(bytes + "extra"), Catch::StartsWith(name) && Catch::Contains("after the checksum"));
  }
  SECTION("corrupt: a flipped byte in the header or in the weights") {
    for (std::size_t at : {std::size_t{40}, bytes.size() / 2, bytes.size() - 12}) {
      std::string b = bytes;
      b[at] = static_cast<char>(b[at] ^ 0x10);
      INFO("flipped byte " << at);
      const std::string why = refused(b);
      CHECK_THAT(why, Catch::StartsWith(name));
      CHECK_THAT(why, Catch::Contains("checksum") || Catch::Contains("header"));
    }
  }
  SECTION("input names other than expected") {
    auto names = feature_names("AU", 35);
    names[7] = "AU07_r";
    CHECK_THROWS_WITH(load_model(file, {{"audio", feature_names("audio_", 25)}, {"face", names}}),
                      Catch::StartsWith(file.string()) && Catch::Contains("face") && Catch::Contains("AU7") &&
                          Catch::Contains("AU07_r"));
    CHECK_THROWS_WITH(load_model(file, {{"audio", feature_names("audio_", 24)}}),
                      Catch::StartsWith(file.string()) && Catch::Contains("25 inputs") && Catch::Contains("24"));
    CHECK_THROWS_WITH(load_model(file, {{"early", feature_names("x", 60)}}),
                      Catch::StartsWith(file.string()) && Catch::Contains("no network 'early'"));
  }
}
