// utility.session keeping the per-second audio and face features with the session, for a
// study that opts in (`record_features = true`): features-audio.csv and features-face.csv in
// the record, one row per second in session seconds, written as they come; nothing for a
// study that does not.
#include "../plugin/test_helpers.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/vita.hpp>

#include <catch2/catch.hpp>
#include <vita_test/plugin_node.hpp>
#include <vita_test/temp_dir.hpp>

#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using nlohmann::json;
using vita::test::TempDir;

namespace {

fs::path study_file(const TempDir& dir, const std::string& extra) {
  return dir.write("study.toml", "[study]\nname = \"features\"\nweeks = [\"savouring\"]\nturns = 2\n" + extra);
}

std::shared_ptr<vita::Node> session_node(const fs::path& study, const fs::path& records) {
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  return vita::test::configured_node(registry, "utility.session",
                                     {{"study", study.string()}, {"records", records.string()}});
}

json call(vita::Node& node, vita::Context& ctx, const std::string& service, const json& fields) {
  vita::msg::Record r;
  r.fields = fields;
  return vita::msg::Record::from_message(node.on_request(ctx, service, r.to_message())).fields;
}

// One per-second vector as the features nodes publish it, stamped `at_s` after `origin_ns`.
void feed(vita::Node& node, vita::Context& ctx, const std::string& port, std::int64_t origin_ns, double at_s,
          const std::vector<std::string>& names, const std::vector<double>& values) {
  vita::msg::FeatureVector f;
  f.names = names;
  f.values = Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
  f.header.steady_ns = origin_ns + static_cast<std::int64_t>(at_s * 1e9);
  const vita::Message m = f.to_message();
  node.on_message(ctx, vita::Input{port, m});
}

std::vector<std::vector<std::string>> read_csv(const fs::path& file) {
  std::ifstream in(file);
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    rows.push_back(cells);
  }
  return rows;
}

}  // namespace

TEST_CASE("a study that records features keeps each modality's per-second vectors in the record, in session seconds",
          "[session][features]") {
  TempDir dir;
  auto node = session_node(study_file(dir, "record_features = true\n"), dir.path() / "records");
  vita::testing::RecordingContext ctx;
  const std::int64_t before = vita::steady_now_ns();
  const fs::path record = call(*node, ctx, "begin", {{"coachee", "P07"}, {"week", 1}})["record_dir"].get<std::string>();
  const std::vector<std::string> voice = {"t_s", "Loudness_sma3", "F0semitoneFrom27.5Hz_sma3nz"};
  feed(*node, ctx, "audio_features", before, 1.5, voice, {1.0, 0.25, 31.5});
  feed(*node, ctx, "audio_features", before, 2.5, voice, {2.0, 0.5, 33.0});
  feed(*node, ctx, "face_features", before, 1.7, {"AU01_r", "AU12_c"}, {1.25, 1.0});

  // Written as they come, before the session ends: a session killed now keeps them.
  auto audio = read_csv(record / "features-audio.csv");
  REQUIRE(audio.size() == 3);
  CHECK(audio[0] == std::vector<std::string>{"session_s", "t_s", "Loudness_sma3", "F0semitoneFrom27.5Hz_sma3nz"});
  // Session seconds: from begin, which came after `before`, so a little under the offset.
  const double first = std::stod(audio[1][0]), second = std::stod(audio[2][0]);
  CHECK(first <= 1.5);
  CHECK(first > 1.0);
  CHECK(second - first == Approx(1.0).margin(1e-3));
  CHECK(std::stod(audio[1][2]) == Approx(0.25));
  CHECK(std::stod(audio[2][3]) == Approx(33.0));
  auto face = read_csv(record / "features-face.csv");
  REQUIRE(face.size() == 2);
  CHECK(face[0] == std::vector<std::string>{"session_s", "AU01_r", "AU12_c"});
  CHECK(std::stod(face[1][1]) == Approx(1.25));

  // A vector with other names: its values go under the header's names, a missing one empty,
  // and one warning names what the header lacks.
  feed(*node, ctx, "audio_features", before, 3.5, {"Loudness_sma3", "jitterLocal_sma3nz"}, {0.75, 0.01});
  feed(*node, ctx, "audio_features", before, 4.5, {"Loudness_sma3", "jitterLocal_sma3nz"}, {0.5, 0.02});
  audio = read_csv(record / "features-audio.csv");
  REQUIRE(audio.size() == 5);
  CHECK(audio[3][1].empty());
  CHECK(std::stod(audio[3][2]) == Approx(0.75));
  CHECK(audio[3][3].empty());
  int warnings = 0;
  for (const auto& l : ctx.log_lines())
    if (l.level == spdlog::level::warn && l.text.find("jitterLocal_sma3nz") != std::string::npos) ++warnings;
  CHECK(warnings == 1);

  call(*node, ctx, "end", {{"reason", "completed"}});
  const json meta = json::parse(std::ifstream(record / "session.json"));
  CHECK(meta.at("features") == json({{"audio", {{"file", "features-audio.csv"}, {"rows", 4}}},
                                     {"face", {{"file", "features-face.csv"}, {"rows", 1}}}}));
}

TEST_CASE("a study that does not record features writes no feature files", "[session][features]") {
  TempDir dir;
  auto node = session_node(study_file(dir, ""), dir.path() / "records");
  vita::testing::RecordingContext ctx;
  const std::int64_t before = vita::steady_now_ns();
  const fs::path record = call(*node, ctx, "begin", {{"coachee", "P07"}, {"week", 1}})["record_dir"].get<std::string>();
  feed(*node, ctx, "audio_features", before, 1.0, {"Loudness_sma3"}, {0.25});
  feed(*node, ctx, "face_features", before, 1.0, {"AU01_r"}, {0.5});
  call(*node, ctx, "end", {{"reason", "completed"}});
  CHECK_FALSE(fs::exists(record / "features-audio.csv"));
  CHECK_FALSE(fs::exists(record / "features-face.csv"));
  CHECK_FALSE(json::parse(std::ifstream(record / "session.json")).contains("features"));
}

TEST_CASE("record_features that is not a boolean is refused with the study file and line", "[session][features]") {
  TempDir dir;
  const fs::path study = study_file(dir, "record_features = \"yes\"\n");
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  try {
    vita::test::configured_node(registry, "utility.session",
                                {{"study", study.string()}, {"records", (dir.path() / "r").string()}});
    FAIL("configured");
  } catch (const vita::ConfigError& e) {
    CHECK_THAT(e.what(), Catch::Contains("study.toml:5") && Catch::Contains("study.record_features") &&
                             Catch::Contains("expected true or false"));
  }
}

TEST_CASE("the session counts rupture events, and keeps detector.rupture's per-window probabilities uncounted",
          "[session][rupture]") {
  TempDir dir;
  auto node = session_node(study_file(dir, ""), dir.path() / "records");
  vita::testing::RecordingContext ctx;
  const fs::path record = call(*node, ctx, "begin", {{"coachee", "P07"}, {"week", 1}})["record_dir"].get<std::string>();
  auto send = [&](const std::string& label) {
    vita::msg::Event e;
    e.label = label;
    e.probability = 0.4;
    e.data = {{"inputs", "audio"}, {"start_s", 0}, {"end_s", 10}};
    node->on_message(ctx, vita::Input{"rupture", e.to_message()});
  };
  for (int i = 0; i < 5; ++i) send("rupture_probability");
  send("rupture");
  send("rupture");
  call(*node, ctx, "end", {{"reason", "completed"}});
  CHECK(json::parse(std::ifstream(record / "session.json")).at("ruptures") == 2);
  // All seven are in the record, with what each window was judged on.
  int kept = 0;
  std::ifstream events(record / "events.jsonl");
  for (std::string line; std::getline(events, line);) {
    const json e = json::parse(line);
    if (e["type"] == "event" && e["body"]["data"].value("inputs", "") == "audio") ++kept;
  }
  CHECK(kept == 7);
}
