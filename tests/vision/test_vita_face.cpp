// `vita face` as a user runs it: the real executable on face-api's demo photos and on a video
// made here, its JSON lines, and its exit codes with the bad file named.
#include "vision_test_support.hpp"

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <sstream>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nlohmann::json;
using vita::test::run_command;
using vita::test::shell_quote;

namespace {

vita::test::CommandResult vita_face(const std::string& args) {
  return run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " face " + args);
}

// stdout only (stderr to /dev/null): the JSON lines.
std::vector<json> json_lines(const std::string& args, int* status) {
  const auto r = run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " face " + args + " 2>/dev/null");
  *status = r.status;
  std::vector<json> out;
  std::istringstream in(r.out);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(json::parse(line));
  return out;
}

std::string photo(int n) { return shell_quote(vision_test::demo_photo(n).string()); }

}  // namespace

TEST_CASE("vita face --detector hog --json: every face of each photo with box, landmarks, expressions, valence",
          "[vision][cli]") {
  int status = -1;
  std::string args = "--json --detector hog";
  for (int n = 1; n <= 6; ++n) args += " " + photo(n);
  const auto lines = json_lines(args, &status);
  CHECK(status == 0);
  REQUIRE(lines.size() == 6);
  // What the HOG frontal detector finds of the marked faces (test_face_detection.cpp).
  const std::vector<std::size_t> expected = {3, 1, 3, 3, 5, 4};
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto& l = lines[i];
    CAPTURE(l["file"]);
    CHECK(l["file"] == vision_test::demo_photo(static_cast<int>(i) + 1).string());
    CHECK(l["width"] == 1920);
    REQUIRE(l["faces"].size() == expected[i]);
    int coachees = 0;
    for (const auto& f : l["faces"]) {
      CHECK(f["landmarks"] == 68);
      CHECK(f["box"]["width"].get<double>() > 100);
      CHECK(f["confidence"].get<double>() > 0.5);
      double total = 0;
      for (const auto& [label, p] : f["expressions"].items()) total += p.get<double>();
      CHECK(f["expressions"].size() == 7);
      CHECK(total == Approx(1.0).margin(1e-6));
      CHECK(std::abs(f["valence"].get<double>()) <= 1.0);
      CHECK(std::abs(f["arousal"].get<double>()) <= 1.0);
      coachees += f["coachee"].get<bool>() ? 1 : 0;
    }
    CHECK(coachees == 1);
  }
  // sample3: the middle and right women smile broadly: positive valence, "happy" on top.
  int smiling = 0;
  for (const auto& f : lines[2]["faces"]) {
    const double cx = f["box"]["x"].get<double>() + f["box"]["width"].get<double>() / 2;
    if (cx < 1000) continue;
    ++smiling;
    CHECK(f["valence"].get<double>() > 0.3);
    CHECK(f["expressions"]["happy"].get<double>() > 0.5);
  }
  CHECK(smiling == 2);
}

TEST_CASE("vita face prints a readable summary per photo", "[vision][cli]") {
  const auto r = vita_face(photo(6));
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Contains("sample6.jpg: 1920x1537, 4 face(s)") && Contains("(coachee)") &&
                        Contains("landmarks 68") && Contains("happy") && Contains("valence") && Contains("pose yaw"));
}

TEST_CASE("vita face --video: one summary per second of video", "[vision][cli]") {
  vita::test::TempDir dir;
  const fs::path video = dir.path() / "two_seconds.avi";
  vision_test::write_video(video, vision_test::test_scenes(), 8, 640, 480);
  int status = -1;
  const auto lines = json_lines("--video " + shell_quote(video.string()) + " --json", &status);
  CHECK(status == 0);
  REQUIRE(lines.size() == 2);
  for (std::size_t i = 0; i < 2; ++i) {
    CHECK(lines[i]["second"] == i);
    CHECK(lines[i]["frames"] == 8);
    CHECK(lines[i]["coachee_frames"] == 8);
    CHECK(lines[i]["faces_per_frame"].get<double>() >= 1.0);
    CHECK(lines[i].contains("pose_deg"));
  }
  // The first scene is sample3's smiling middle face.
  CHECK(lines[0]["valence"].get<double>() > 0.3);
  const auto text = vita_face("--video " + shell_quote(video.string()));
  CHECK(text.status == 0);
  CHECK_THAT(text.out, Contains("0s  frames   8  coachee   8") && Contains("1s  frames   8"));
}

TEST_CASE("vita face: bad files are named, exit codes", "[vision][cli]") {
  vita::test::TempDir dir;
  const auto not_image = dir.write("notes.jpg", "not a picture\n");
  SECTION("a missing and an undecodable image: exit 3, both named, the good one still done") {
    const auto r = vita_face("--json /nonexistent/face.jpg " + shell_quote(not_image.string()) + " " + photo(3));
    CHECK(r.status == 3);
    CHECK_THAT(r.out, Contains("/nonexistent/face.jpg: no such file") &&
                          Contains(not_image.string() + ": not an image OpenCV can decode") && Contains("sample3.jpg"));
  }
  SECTION("a missing or undecodable video: exit 3, named") {
    const auto missing = vita_face("--video /nonexistent/clip.avi");
    CHECK(missing.status == 3);
    CHECK_THAT(missing.out, Contains("/nonexistent/clip.avi: no such file"));
    const auto bad = vita_face("--video " + shell_quote(not_image.string()));
    CHECK(bad.status == 3);
    CHECK_THAT(bad.out, Contains(not_image.string()));
  }
  SECTION("a missing model: exit 1, named") {
    const auto r = vita_face("--landmarks-model /nonexistent/sp.dat " + photo(3));
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("/nonexistent/sp.dat"));
    const auto e = vita_face("--expression-model /nonexistent/model " + photo(3));
    CHECK(e.status == 1);
    CHECK_THAT(e.out, Contains("/nonexistent/model"));
  }
  SECTION("usage errors: exit 2") {
    CHECK(vita_face("").status == 2);
    CHECK(vita_face("--upsample 3 x.jpg").status == 2);
    CHECK_THAT(vita_face("--upsample 3 x.jpg").out, Contains("--upsample needs 0, 1 or 2, got '3'"));
    CHECK(vita_face("--threshold high x.jpg").status == 2);
    CHECK(vita_face("--bogus x.jpg").status == 2);
    CHECK(vita_face("--video a.avi b.jpg").status == 2);
  }
}

namespace {

// The faces `vita face --json` printed for photos with a network detector (SSD or tiny face):
// landmarks on each, confidence above the detector's threshold and equal to its score, one
// coachee per photo.
void check_network_faces(const std::vector<json>& lines, double threshold) {
  for (const auto& l : lines) {
    int coachees = 0;
    for (const auto& f : l["faces"]) {
      CHECK(f["landmarks"] == 68);
      CHECK(f["confidence"].get<double>() > threshold);
      CHECK(f["confidence"] == f["score"]);
      coachees += f["coachee"].get<bool>() ? 1 : 0;
    }
    CHECK(coachees == 1);
  }
}

}  // namespace

TEST_CASE("vita face --detector ssd_mobilenet: every visible face, turned ones too", "[vision][cli][ssd]") {
  int status = -1;
  const auto lines = json_lines("--json --detector ssd_mobilenet " + photo(2) + " " + photo(4), &status);
  CHECK(status == 0);
  REQUIRE(lines.size() == 2);
  // sample2: three faces (HOG: one); sample4: four (HOG: three).
  CHECK(lines[0]["faces"].size() == 3);
  CHECK(lines[1]["faces"].size() == 4);
  check_network_faces(lines, 0.5);
  // A stricter confidence drops sample2's weaker faces (the profile scores about 0.76).
  const auto strict = json_lines("--json --detector ssd_mobilenet --min-confidence 0.9 " + photo(2), &status);
  CHECK(status == 0);
  REQUIRE(strict.size() == 1);
  CHECK(strict[0]["faces"].size() < 3);
}

TEST_CASE("vita face refuses an unknown detector, a bad confidence and a missing SSD model", "[vision][cli][ssd]") {
  auto r = vita_face("--detector yolo " + photo(1));
  CHECK(r.status == 2);
  CHECK_THAT(r.out, Contains("--detector") && Contains("'yolo'"));
  r = vita_face("--detector ssd_mobilenet --min-confidence 0 " + photo(1));
  CHECK(r.status == 2);
  CHECK_THAT(r.out, Contains("--min-confidence"));
  r = vita_face("--detector ssd_mobilenet --ssd-model /nonexistent/ssd " + photo(1));
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("/nonexistent/ssd/ssd_mobilenetv1_model-weights_manifest.json"));
}

TEST_CASE("vita face --detector tiny_face: every visible face, turned ones too", "[vision][cli][tiny]") {
  int status = -1;
  const auto lines = json_lines("--json --detector tiny_face " + photo(2) + " " + photo(4), &status);
  CHECK(status == 0);
  REQUIRE(lines.size() == 2);
  // sample2: three faces (HOG: one); sample4: four (HOG: three), at input 512 and score 0.3.
  CHECK(lines[0]["faces"].size() == 3);
  CHECK(lines[1]["faces"].size() == 4);
  check_network_faces(lines, 0.3);
  // face-api's default threshold 0.5 drops sample2's profile (0.31); input 416 finds fewer.
  const auto strict = json_lines("--json --detector tiny_face --score-threshold 0.5 " + photo(2), &status);
  CHECK(status == 0);
  REQUIRE(strict.size() == 1);
  CHECK(strict[0]["faces"].size() == 2);
  CHECK(vita_face("--detector tiny_face --input-size 500 " + photo(2)).status == 2);
  CHECK(vita_face("--detector tiny_face --score-threshold 1 " + photo(2)).status == 2);
  const auto r = vita_face("--detector tiny_face --ssd-model /nonexistent/tiny " + photo(1));
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("/nonexistent/tiny/tiny_face_detector_model-weights_manifest.json"));
}

TEST_CASE("vita face without --detector runs detector.face's default, the tiny face detector", "[vision][cli][tiny]") {
  int status = -1;
  std::string photos;
  for (int n = 1; n <= 6; ++n) photos += " " + photo(n);
  const auto lines = json_lines("--json" + photos, &status);
  CHECK(status == 0);
  REQUIRE(lines.size() == 6);
  // Every visible face of the six photos, 22 (HOG: 19), as with --detector tiny_face.
  const std::vector<std::size_t> expected = {3, 3, 3, 4, 5, 4};
  const auto tiny = json_lines("--json --detector tiny_face" + photos, &status);
  REQUIRE(tiny.size() == 6);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    CAPTURE(i);
    CHECK(lines[i]["faces"].size() == expected[i]);
    CHECK(lines[i] == tiny[i]);
  }
  check_network_faces(lines, 0.3);
  CHECK(vita_face("--close-input-size 100 " + photo(2)).status == 2);
}
