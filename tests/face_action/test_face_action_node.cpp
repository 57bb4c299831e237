// The real detector.face_action plugin, loaded as a shared library: its three sources
// (landmark messages, an OpenFace CSV file, the FeatureExtraction binary) must publish the
// same 35-feature message, names, order and types, and the CSV sources the file's values.
#include "../plugin/test_helpers.hpp"
#include "face_action_support.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita_test/plugin_node.hpp>

#include <catch2/catch.hpp>

#include <sys/stat.h>

using Catch::Matchers::Contains;
using nlohmann::json;
namespace fs = std::filesystem;
using face_action_test::CsvRow;

namespace {

vita::core::PluginRegistry& registry() {
  static vita::core::PluginRegistry r({VITA_PLUGIN_DIR});
  return r;
}

std::shared_ptr<vita::Node> node(const json& params) {
  return vita::test::configured_node(registry(), "detector.face_action", params);
}

std::vector<vita::msg::FeatureVector> published(const vita::testing::RecordingContext& ctx, const std::string& port) {
  std::vector<vita::msg::FeatureVector> out;
  for (const auto& [p, m] : ctx.published) {
    if (p != port) continue;
    CHECK(m.type == "features");
    out.push_back(vita::msg::FeatureVector::from_message(m));
  }
  return out;
}

// Ten rows, 0.1 s apart, of real faces: rows 0-5 the same face (the neutral span of 0.5 s),
// then other faces, one row untracked. The AU columns hold distinct values that no estimate
// would give, so the CSV source is seen to pass OpenFace's own numbers through.
std::vector<CsvRow> fixture_rows() {
  std::vector<CsvRow> rows;
  const auto& boxes = face_action_test::face_boxes();
  for (int i = 0; i < 10; ++i) {
    CsvRow r;
    r.timestamp = 0.1 * i;
    r.success = i != 7;
    r.landmarks = face_action_test::landmarks_of(boxes[static_cast<std::size_t>(i < 6 ? 1 : i - 4)]);
    for (std::size_t k = 0; k < vita::face_action::kFeatureCount; ++k)
      r.aus[k] = k < vita::face_action::kIntensityCount
                     ? std::round((0.37 * (i + 1) + 0.11 * k) * 100) / 100 * (r.success ? 1 : 0)
                     : ((i + k) % 2 == 0 && r.success ? 1.0 : 0.0);
    rows.push_back(r);
  }
  return rows;
}

// What a node publishes from the CSV at `file` when all rows play at once.
vita::testing::RecordingContext play_csv(const json& params) {
  auto n = node(params);
  vita::testing::RecordingContext ctx;
  n->start(ctx);
  n->on_timer(ctx, 1);
  n->stop(ctx);
  return ctx;
}

void check_same_schema(const vita::msg::FeatureVector& a, const vita::msg::FeatureVector& b) {
  CHECK(a.names == b.names);
  CHECK(a.names == vita::face_action::feature_names());
  CHECK(a.values.size() == b.values.size());
  CHECK(a.values.size() == 35);
}

}  // namespace

TEST_CASE("landmark messages in, 35 OpenFace features per frame and per second out", "[face_action][plugin]") {
  auto n = node({{"baseline_s", 0.5}});
  vita::testing::RecordingContext ctx;
  n->start(ctx);
  const auto rows = fixture_rows();
  for (const auto& r : rows) {
    auto v = face_action_test::landmark_features(r.landmarks, r.timestamp);
    if (!r.success) {  // the landmark detector's own flag
      v.names.push_back("success");
      v.values.conservativeResize(v.values.size() + 1);
      v.values[v.values.size() - 1] = 0;
    }
    const auto message = v.to_message();
    n->on_message(ctx, vita::Input{"landmarks", message, 0});
  }
  n->stop(ctx);
  const auto actions = published(ctx, "actions");
  REQUIRE(actions.size() == rows.size());
  for (const auto& a : actions) CHECK(a.names == vita::face_action::feature_names());
  // The neutral span: the same face, no action.
  for (int i = 0; i < 6; ++i) CHECK(actions[static_cast<std::size_t>(i)].values.cwiseAbs().maxCoeff() == 0.0);
  // Another person against the first one's neutral face moves something; the untracked frame is zeros.
  CHECK(actions[6].values.maxCoeff() > 0.0);
  CHECK(actions[7].values.cwiseAbs().maxCoeff() == 0.0);
  // 1 s of frames (0.0 .. 0.9): one per-second message at stop, the mean of the ten.
  const auto seconds = published(ctx, "per_second");
  REQUIRE(seconds.size() == 1);
  check_same_schema(seconds[0], actions[0]);
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(35);
  for (const auto& a : actions) mean += a.values / 10.0;
  CHECK((seconds[0].values - mean).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("a landmark message without the OpenFace names fails naming the missing one", "[face_action][plugin]") {
  auto n = node(json::object());
  vita::testing::RecordingContext ctx;
  auto v = face_action_test::landmark_features(face_action_test::landmarks_of(face_action_test::face_boxes()[0]), 0);
  v.names[68 + 5] = "why_5";
  const auto message = v.to_message();
  CHECK_THROWS_WITH(n->on_message(ctx, vita::Input{"landmarks", message, 0}),
                    Contains("no 'y_5'") && Contains("x_0..x_67"));
}

TEST_CASE("OpenFace CSV input: the same message as the geometric estimator, OpenFace's values",
          "[face_action][plugin][openface]") {
  vita::test::TempDir dir;
  const auto rows = fixture_rows();
  for (const std::string sep : {",", ", "}) {
    INFO("separator '" << sep << "'");
    const auto csv = dir.write("video1.csv", face_action_test::openface_csv(rows, sep));

    const auto from_file = play_csv({{"source", "openface_csv"}, {"csv", csv.string()}, {"playback_speed", 0}});
    const auto file_actions = published(from_file, "actions");
    REQUIRE(file_actions.size() == rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i) {
      INFO("row " << i);
      for (std::size_t k = 0; k < 35; ++k)
        CHECK(file_actions[i].values[static_cast<Eigen::Index>(k)] == rows[i].aus[k]);
    }

    // The geometric estimator on the same landmarks, as messages: the same schema.
    auto geometric = node({{"baseline_s", 0.5}});
    vita::testing::RecordingContext ctx;
    for (const auto& r : rows) {
      if (!r.success) continue;
      const auto message = face_action_test::landmark_features(r.landmarks, r.timestamp).to_message();
      geometric->on_message(ctx, vita::Input{"landmarks", message, 0});
    }
    const auto geometric_actions = published(ctx, "actions");
    REQUIRE(geometric_actions.size() == 9);
    check_same_schema(file_actions[0], geometric_actions[0]);
    CHECK(from_file.published[0].second.type == ctx.published[0].second.type);

    // au_source = landmarks: the file's x_i, y_i through the estimator give the estimator's values.
    const auto estimated = published(play_csv({{"source", "openface_csv"},
                                               {"csv", csv.string()},
                                               {"playback_speed", 0},
                                               {"au_source", "landmarks"},
                                               {"baseline_s", 0.5}}),
                                     "actions");
    REQUIRE(estimated.size() == rows.size());
    std::size_t g = 0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      INFO("row " << i);
      check_same_schema(estimated[i], file_actions[i]);
      if (!rows[i].success) {
        CHECK(estimated[i].values.cwiseAbs().maxCoeff() == 0.0);
        continue;
      }
      CHECK((estimated[i].values - geometric_actions[g++].values).cwiseAbs().maxCoeff() < 1e-9);
    }

    // Per-second means from the file's timestamps.
    const auto seconds = published(from_file, "per_second");
    REQUIRE(seconds.size() == 1);
    CHECK(seconds[0].values[0] == Approx([&] {
            double s = 0;
            for (const auto& r : rows) s += r.aus[0];
            return s / 10;
          }()));
  }
}

TEST_CASE("OpenFace CSV errors name the file, line, column and value", "[face_action][plugin][openface]") {
  vita::test::TempDir dir;
  auto rows = fixture_rows();
  rows.resize(3);
  std::string text = face_action_test::openface_csv(rows, ",");
  auto configure = [&](const std::string& content) {
    const auto csv = dir.write("bad.csv", content);
    return [csv] { node({{"source", "openface_csv"}, {"csv", csv.string()}}); };
  };
  SECTION("a value that is not a number") {
    // Row 2 (line 3): its AU12_r cell. Columns: 679 + 8 is AU12_r.
    std::vector<std::string> lines;
    std::stringstream ss(text);
    for (std::string l; std::getline(ss, l);) lines.push_back(l);
    std::vector<std::string> cells;
    std::stringstream cs(lines[2]);
    for (std::string c; std::getline(cs, c, ',');) cells.push_back(c);
    cells[679 + 8] = "n/a";
    std::string joined;
    for (std::size_t i = 0; i < cells.size(); ++i) joined += (i ? "," : "") + cells[i];
    lines[2] = joined;
    std::string all;
    for (const auto& l : lines) all += l + "\n";
    CHECK_THROWS_WITH(configure(all)(), Contains("bad.csv:3: column 'AU12_r': expected a number, got \"n/a\""));
  }
  SECTION("a partial AU set") {
    const auto header_end = text.find('\n');
    std::string header = text.substr(0, header_end);
    header.replace(header.find("AU17_r"), 6, "AU17_x");
    CHECK_THROWS_WITH(configure(header + text.substr(header_end))(), Contains("bad.csv:1") && Contains("AU17_r"));
  }
  SECTION("no timestamp (FaceLandmarkImg output)") {
    CHECK_THROWS_WITH(configure("face,confidence,AU01_r\n0,0.9,1.0\n")(), Contains("no column 'timestamp'"));
  }
  SECTION("a short row") {
    CHECK_THROWS_WITH(configure(text + "1,0,0.5\n")(), Contains("bad.csv:5: 3 values, the header has 714 columns"));
  }
  SECTION("a missing file") {
    CHECK_THROWS_WITH(node({{"source", "openface_csv"}, {"csv", (dir.path() / "none.csv").string()}}),
                      Contains("none.csv: cannot open"));
  }
}

TEST_CASE("source = openface_binary runs FeatureExtraction from PATH, or says clearly it is absent",
          "[face_action][plugin][openface]") {
  vita::test::TempDir dir;
  const auto rows = fixture_rows();
  const auto fixture = dir.write("fixture.csv", face_action_test::openface_csv(rows, ", "));
  const auto video = dir.write("clip.avi", "not really a video: the stand-in binary below does not read it");
  // A stand-in for OpenFace's binary with its command line: -f VIDEO -out_dir DIR ... ->
  // DIR/<video stem>.csv. It records its arguments so the test sees what VITA passed.
  const auto bin = dir.path() / "bin";
  dir.write("bin/FeatureExtraction",
            "#!/bin/sh\n"
            "echo \"$@\" > " +
                (dir.path() / "args.txt").string() +
                "\n"
                "while [ $# -gt 0 ]; do case $1 in -f) f=$2; shift;; -out_dir) o=$2; shift;; esac; shift; done\n"
                "[ -n \"$FAIL\" ] && { echo 'could not open the video' >&2; exit 3; }\n"
                "b=$(basename \"$f\"); cp " +
                fixture.string() + " \"$o/${b%.*}.csv\"\n");
  ::chmod((bin / "FeatureExtraction").c_str(), 0755);

  SECTION("present: its CSV plays as openface_csv would") {
    vita::test::ScopedEnv path("PATH", bin.string() + ":" + std::getenv("PATH"));
    const auto ctx = play_csv({{"source", "openface_binary"},
                               {"video", video.string()},
                               {"out_dir", (dir.path() / "out").string()},
                               {"playback_speed", 0},
                               {"openface_args", {"-multi_view", "1"}}});
    const auto actions = published(ctx, "actions");
    REQUIRE(actions.size() == rows.size());
    for (std::size_t i = 0; i < rows.size(); ++i)
      for (std::size_t k = 0; k < 35; ++k) CHECK(actions[i].values[static_cast<Eigen::Index>(k)] == rows[i].aus[k]);
    std::ifstream args_file(dir.path() / "args.txt");
    const std::string args((std::istreambuf_iterator<char>(args_file)), std::istreambuf_iterator<char>());
    CHECK_THAT(args,
               Contains("-f " + video.string()) && Contains("-aus") && Contains("-2Dfp") && Contains("-multi_view 1"));
  }
  SECTION("failing: its exit status and output are in the error") {
    vita::test::ScopedEnv path("PATH", bin.string() + ":" + std::getenv("PATH"));
    vita::test::ScopedEnv fail("FAIL", "1");
    CHECK_THROWS_WITH(
        node({{"source", "openface_binary"}, {"video", video.string()}, {"out_dir", (dir.path() / "out").string()}}),
        Contains("exit status 3") && Contains("could not open the video"));
  }
  SECTION("absent: a configure error naming the program and PATH") {
    vita::test::ScopedEnv path("PATH", (dir.path() / "empty").string());
    try {
      node({{"source", "openface_binary"}, {"video", video.string()}});
      FAIL("configure should have failed");
    } catch (const vita::ConfigError& e) {
      CHECK(e.key() == "executable");
      CHECK_THAT(e.what(), Contains("FeatureExtraction is not on PATH") && Contains((dir.path() / "empty").string()));
    }
  }
}
