// A real pipeline: sensor.image_sequence plays face crops (cut from face-api's demo photos and
// written as PNG) as video frames, detector.face_expression treats each frame as the face,
// utility.recorder keeps what it publishes. Smiling faces must come out with positive valence
// and downcast, unsmiling ones with negative valence, frame by frame and after smoothing.
#include "../runtime/runtime_helpers.hpp"
#include "face_test_support.hpp"

#include <nlohmann/json.hpp>

#include <thread>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nlohmann::json;

namespace {

using vita_test::real_plugins_header;

struct Recorded {
  std::vector<json> expressions, affect;
};

// Writes the crops with look `look` as PNG (each `repeat` times, in order) into `folder`.
void write_crops(const fs::path& folder, const std::string& look, int repeat) {
  fs::create_directories(folder);
  int n = 0;
  for (const auto& c : face_test::sample_crops()) {
    if (c.look != look) continue;
    cv::Mat bgr;
    cv::cvtColor(face_test::crop_mat(c), bgr, cv::COLOR_RGB2BGR);
    for (int r = 0; r < repeat; ++r) {
      char name[32];
      std::snprintf(name, sizeof name, "%03d.png", n++);
      REQUIRE(cv::imwrite((folder / name).string(), bgr));
    }
  }
  REQUIRE(n > 0);
}

Recorded run_sequence(const vita_test::TempDir& dir, const fs::path& folder, const std::string& format) {
  const auto file = dir.write("faces.toml", real_plugins_header("face_expression_sequence") + R"(
[[node]]
id = "camera"
plugin = "sensor.image_sequence"
params = { folder = ")" + folder.string() + R"(", fps = 25, format = ")" +
                                                format + R"(", stop_at_end = true }

[[node]]
id = "face"
plugin = "detector.face_expression"
params = { face_source = "whole_frame", smoothing_s = 0.5 }
inputs = { frames = "camera/frames" }

[[node]]
id = "expressions"
plugin = "utility.recorder"
params = { file = "expressions.jsonl" }
inputs = { in = "face/expressions" }

[[node]]
id = "affect"
plugin = "utility.recorder"
params = { file = "affect.jsonl" }
inputs = { in = "face/affect" }
)");
  for (const char* name : {"expressions.jsonl", "affect.jsonl"}) fs::remove(dir.path() / name);
  auto rt = vita_test::make_runtime(file);
  rt->start();
  rt->wait();
  Recorded r;
  for (const auto& line : vita_test::read_lines(dir.path() / "expressions.jsonl"))
    r.expressions.push_back(json::parse(line));
  for (const auto& line : vita_test::read_lines(dir.path() / "affect.jsonl")) r.affect.push_back(json::parse(line));
  return r;
}

double value(const json& line, const char* name) { return line.at("body").at("values").at(name).get<double>(); }

}  // namespace

TEST_CASE("image sequence -> face expression: smiles are positive, downcast faces negative",
          "[face][expression][runtime]") {
  vita_test::TempDir dir;
  write_crops(dir.path() / "smiling", "smiling", 3);
  write_crops(dir.path() / "downcast", "downcast", 2);

  for (const std::string format : {"bgr8", "rgb8"}) {
    INFO("frames as " << format);
    const auto smiling = run_sequence(dir, dir.path() / "smiling", format);
    REQUIRE(smiling.expressions.size() == 6);
    REQUIRE(smiling.affect.size() == 6);
    for (const auto& e : smiling.expressions) {
      INFO(e.dump());
      CHECK(value(e, "valence") > 0.3);
      CHECK(value(e, "happy") > 0.5);
    }
    CHECK(value(smiling.affect.back(), "valence") > 0.3);

    const auto downcast = run_sequence(dir, dir.path() / "downcast", format);
    REQUIRE(downcast.expressions.size() == 6);
    for (const auto& e : downcast.expressions) {
      INFO(e.dump());
      CHECK(value(e, "valence") < -0.3);
    }
    CHECK(value(downcast.affect.back(), "valence") < -0.3);
  }
}

TEST_CASE("sensor.image_sequence plays files in order at its rate and refuses what it cannot read",
          "[face][image_sequence][runtime]") {
  vita_test::TempDir dir;
  // Three images of different sizes, so the order shows in the recorded frames.
  for (int i = 0; i < 3; ++i) {
    cv::Mat m(10 + i, 20 + i, CV_8UC3, cv::Scalar(10, 20, 30 + i));
    REQUIRE(cv::imwrite((dir.path() / ("img" + std::to_string(i) + ".png")).string(), m));
  }
  dir.write("notes.txt", "not an image");
  dir.write("broken.png", "not a png either");

  auto pipeline = [&](const std::string& params) {
    return dir.write("seq.toml", real_plugins_header("image_sequence") + R"(
[[node]]
id = "camera"
plugin = "sensor.image_sequence"
params = { )" + params + R"( }

[[node]]
id = "record"
plugin = "utility.recorder"
params = { file = "frames.jsonl" }
inputs = { in = "camera/frames" }
)");
  };

  SECTION("a list, relative to the folder, looped twice with gray frames") {
    const auto file = pipeline(R"(folder = ".", files = ["img2.png", "img0.png"], fps = 50, format = "gray8")");
    auto rt = vita_test::make_runtime(file);
    rt->start();
    // loop is off: two frames, then nothing; stop after enough ticks for more to have come.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    rt->request_stop("test over");
    rt->wait();
    const auto lines = vita_test::read_lines(dir.path() / "frames.jsonl");
    REQUIRE(lines.size() == 2);
    const auto first = json::parse(lines[0]), second = json::parse(lines[1]);
    CHECK(first["type"] == "video");
    CHECK(first["body"]["width"] == 22);
    CHECK(first["body"]["height"] == 12);
    CHECK(first["body"]["format"] == "gray8");
    CHECK(second["body"]["width"] == 20);
  }

  // What Runtime::start reports for a pipeline that validates but cannot be configured.
  auto start_error = [&](const std::string& params) -> std::string {
    auto rt = vita_test::make_runtime(pipeline(params));
    try {
      rt->start();
    } catch (const std::exception& e) {
      return e.what();
    }
    FAIL("the pipeline started");
    return "";
  };

  SECTION("a folder scan skips non-image names and refuses an undecodable image by name") {
    CHECK_THAT(start_error(R"(folder = ".", fps = 50, stop_at_end = true)"),
               Contains("files") && Contains("broken.png") && Contains("not in a format OpenCV can read"));
  }

  SECTION("the folder in order, stopping at the end") {
    fs::remove(dir.path() / "broken.png");
    auto rt = vita_test::make_runtime(pipeline(R"(folder = ".", fps = 100, stop_at_end = true, format = "rgb8")"));
    rt->start();
    rt->wait();
    const auto lines = vita_test::read_lines(dir.path() / "frames.jsonl");
    REQUIRE(lines.size() == 3);
    for (int i = 0; i < 3; ++i) CHECK(json::parse(lines[static_cast<std::size_t>(i)])["body"]["width"] == 20 + i);
  }

  SECTION("a missing file is named") {
    CHECK_THAT(start_error(R"(files = ["/nonexistent/a.png"])"),
               Contains("/nonexistent/a.png") && Contains("does not exist"));
  }
}
