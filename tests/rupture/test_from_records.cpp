// `vita rupture-data from-records`: session records that utility.session wrote for a study with
// record_features = true become the data set's recordings, labelled by an annotator's spans.
// The records are made by the real session node, so the two sides agree on the format.
#include <vita/core/plugin_registry.hpp>
#include <vita/testing.hpp>
#include <vita/vita.hpp>
#include <vita_rupture/data.hpp>
#include <vita_rupture/records.hpp>
#include <vita_rupture/windows.hpp>

#include <catch2/catch.hpp>
#include <vita_test/plugin_node.hpp>
#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <fstream>

namespace fs = std::filesystem;
namespace r = vita::rupture;
using nlohmann::json;
using vita::test::TempDir;

namespace {

json call(vita::Node& node, vita::Context& ctx, const std::string& service, const json& fields) {
  vita::msg::Record m;
  m.fields = fields;
  return vita::msg::Record::from_message(node.on_request(ctx, service, m.to_message())).fields;
}

// One session of `seconds` s: per second a voice vector (stream time t_s, frames, then the 25
// descriptors, as detector.speech_features publishes them) and, from `face_from_s` on, a face
// vector (the 35 features). The value of every feature in second k is k + its index / 100.
fs::path record_session(const TempDir& dir, const std::string& coachee, int week, int seconds, int face_from_s) {
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  const fs::path study = dir.write("study.toml",
                                   "[study]\nname = \"r\"\nweeks = [\"savouring\", \"gratitude\"]\n"
                                   "record_features = true\n");
  auto node = vita::test::configured_node(registry, "utility.session",
                                          {{"study", study.string()}, {"records", (dir / "records").string()}});
  vita::testing::RecordingContext ctx;
  const std::int64_t origin = vita::steady_now_ns();
  const fs::path record = call(*node, ctx, "begin", {{"coachee", coachee}, {"week", week}})["record_dir"];
  auto feed = [&](const std::string& port, const std::vector<std::string>& names, int k, int lead) {
    vita::msg::FeatureVector f;
    f.names = names;
    f.values.resize(static_cast<Eigen::Index>(names.size()));
    for (Eigen::Index j = 0; j < f.values.size(); ++j) f.values[j] = j < lead ? k : k + (j - lead) / 100.0;
    f.header.steady_ns = origin + static_cast<std::int64_t>((k + 0.5) * 1e9);
    node->on_message(ctx, vita::Input{port, f.to_message()});
  };
  std::vector<std::string> voice = {"t_s", "frames"};
  for (const auto& n : r::audio_names()) voice.push_back(n);
  voice.push_back("Loudness_sma3_voicedMean");  // the summaries' other names are not needed
  for (int k = 0; k < seconds; ++k) {
    feed("audio_features", voice, k, 2);
    if (k >= face_from_s) feed("face_features", r::face_names(), k, 0);
  }
  call(*node, ctx, "end", {{"reason", "completed"}});
  return record;
}

}  // namespace

TEST_CASE("rupture from-records: a session record's features become one recording, labelled by the spans",
          "[rupture][records]") {
  TempDir dir;
  const fs::path record = record_session(dir, "P03", 1, 30, 5);
  const fs::path labels = dir.write("labels.csv", "subject,start_s,end_s\nP03,12,15.8\nP99,1,2\n");
  const auto spans = r::load_spans(labels);
  REQUIRE(spans.size() == 2);
  const auto sessions = r::find_session_records(dir / "records");
  REQUIRE(sessions.size() == 1);
  CHECK(sessions[0].subject == "P03");
  CHECK(sessions[0].dir == record);

  const r::Recording rec = r::recording_from_session(sessions[0], spans);
  CHECK(rec.subject == "P03");
  REQUIRE(rec.rows() == 30 + 25);
  for (std::size_t i = 1; i < rec.rows(); ++i) CHECK(rec.time_s[i] >= rec.time_s[i - 1]);
  // Seconds 12-15 are inside the span (their vectors are stamped k + 0.5 s after begin).
  const r::Seconds secs = r::resample(rec);
  REQUIRE(secs.size() >= 30);
  for (std::size_t k = 0; k < 30; ++k) {
    INFO("second " << k);
    const auto s = static_cast<std::size_t>(static_cast<long long>(k) - secs.start_s);
    CHECK(secs.label[s] == (k >= 12 && k <= 15 ? 1 : 0));
    CHECK(secs.has_audio[s] == 1);
    CHECK(secs.has_face[s] == (k >= 5 ? 1 : 0));
    CHECK(secs.audio(static_cast<Eigen::Index>(s), 3) == Approx(k + 0.03));
    if (k >= 5) CHECK(secs.face(static_cast<Eigen::Index>(s), 34) == Approx(k + 0.34));
  }

  // The command writes what load_recording reads back.
  const auto out = dir / "set";
  const auto run =
      vita::test::run_command(std::string(VITA_EXE) + " rupture-data from-records " + (dir / "records").string() +
                              " --labels " + labels.string() + " --out " + out.string());
  INFO(run.out);
  CHECK(run.status == 0);
  CHECK_THAT(run.out,
             Catch::Contains("wrote 1 recordings") && Catch::Contains("labels.csv:3: no session record of P99"));
  const auto back = r::load_directory(out);
  REQUIRE(back.size() == 1);
  CHECK(back[0].id == "P03-" + record.filename().string());
  CHECK(back[0].rows() == rec.rows());
  CHECK(back[0].label == rec.label);
}

TEST_CASE("rupture from-records: a coachee's several sessions need the span's session", "[rupture][records]") {
  TempDir dir;
  const fs::path one = record_session(dir, "P03", 1, 12, 0);
  const fs::path two = record_session(dir, "P03", 2, 12, 0);
  const auto sessions = r::find_session_records(dir / "records");
  REQUIRE(sessions.size() == 2);
  const std::string cli = std::string(VITA_EXE) + " rupture-data from-records " + (dir / "records").string();
  const auto ambiguous = dir.write("a.csv", "subject,start_s,end_s\nP03,2,4\n");
  const auto refused =
      vita::test::run_command(cli + " --labels " + ambiguous.string() + " --out " + (dir / "x").string());
  CHECK(refused.status == 1);
  CHECK_THAT(refused.out, Catch::Contains("a.csv:2") && Catch::Contains("has 2 sessions"));
  // week<N> or the directory's name says which.
  const auto named =
      dir.write("n.csv", "subject,session,start_s,end_s\nP03,week2,2,4\nP03," + one.filename().string() + ",6,7\n");
  const auto spans = r::load_spans(named);
  const auto first = r::recording_from_session(sessions[0].dir == one ? sessions[0] : sessions[1], spans);
  const auto second = r::recording_from_session(sessions[0].dir == two ? sessions[0] : sessions[1], spans);
  auto labelled_seconds = [](const r::Recording& rec) {
    std::vector<int> at;
    for (std::size_t i = 0; i < rec.rows(); ++i)
      if (rec.label[i] && rec.has_audio[i]) at.push_back(static_cast<int>(rec.time_s[i]));
    return at;
  };
  CHECK(labelled_seconds(first) == std::vector<int>{6});
  CHECK(labelled_seconds(second) == std::vector<int>{2, 3});
}

TEST_CASE("rupture from-records: bad labels and feature files are named with file, line and column",
          "[rupture][records]") {
  TempDir dir;
  auto refusal = [&](const std::string& text) {
    try {
      r::load_spans(dir.write("l.csv", text));
    } catch (const r::DataError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  CHECK_THAT(refusal("subject,start_s\nP1,2\n"), Catch::Contains("missing column end_s"));
  CHECK_THAT(refusal("subject,start_s,end_s,mood\n"), Catch::Contains("l.csv:1: column 4 (mood): unknown column"));
  CHECK_THAT(refusal("subject,start_s,end_s\nP1,two,4\n"), Catch::Contains("l.csv:2: column 2 (start_s)"));
  CHECK_THAT(refusal("subject,start_s,end_s\nP1,1,2\nP1,5,4\n"),
             Catch::Contains("l.csv:3: column 3 (end_s): the span ends before it starts"));
  CHECK_THAT(refusal("subject,start_s,end_s\nP1,1\n"), Catch::Contains("l.csv:2: 2 cells, expected 3"));

  const fs::path record = record_session(dir, "P05", 1, 3, 0);
  const auto sessions = r::find_session_records(record);
  REQUIRE(sessions.size() == 1);
  // A features file without one of the 25 descriptors, and one with a cell that is not a number.
  std::ifstream in(record / "features-audio.csv");
  std::string header, row;
  std::getline(in, header);
  std::getline(in, row);
  in.close();
  const std::string jitter = ",jitterLocal_sma3nz";
  std::string without = header;
  without.replace(without.find(jitter), jitter.size(), ",jitter");
  std::ofstream(record / "features-audio.csv") << without << "\n" << row << "\n";
  CHECK_THROWS_WITH(r::recording_from_session(sessions[0], {}),
                    Catch::Contains("features-audio.csv:1") && Catch::Contains("missing column jitterLocal_sma3nz"));
  // The first descriptor, Loudness_sma3 (after session_s, t_s and frames).
  std::string bad = row;
  std::size_t at = 0;
  for (int comma = 0; comma < 3; ++comma) at = bad.find(',', at) + 1;
  bad.replace(at, bad.find(',', at) - at, "n/a");
  std::ofstream(record / "features-audio.csv") << header << "\n" << bad << "\n";
  CHECK_THROWS_WITH(r::recording_from_session(sessions[0], {}),
                    Catch::Contains("features-audio.csv:2") && Catch::Contains("not a number: 'n/a'"));
}
