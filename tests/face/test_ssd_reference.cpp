// The C++ SSD MobileNet v1 face detector against face-api's own JavaScript: the same images
// (face-api's demo photos, and a 640x480 camera-sized frame cut from one, written as PPM so
// both sides read identical pixels) go through reference.js --detect in Node
// (faceapi.detectAllFaces with SsdMobilenetv1Options, tfjs cpu backend) and through
// vita_face::SsdMobilenetV1. Tolerances: every anchor's score within 1e-3, the same boxes after
// suppression, each edge within 1 px and each score within 1e-3.
#include "face_test_support.hpp"

#include "vita_face/ssd_mobilenet.hpp"

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <sstream>

namespace fs = std::filesystem;

namespace {

cv::Mat demo_rgb(int sample) {
  const auto file = face_test::face_api_dir() / "demo" / ("sample" + std::to_string(sample) + ".jpg");
  const cv::Mat bgr = cv::imread(file.string(), cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error(file.string() + ": cannot read (run npm ci in the plugin folder)");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

}  // namespace

TEST_CASE("the C++ SSD MobileNet v1 matches face-api's detectAllFaces: scores 1e-3, boxes 1 px",
          "[face][ssd][node]") {
  vita::test::TempDir dir;
  // Two photos with turned and bowed faces, a taller one (other padding), and a 640x480
  // frame as a camera gives (sample3's middle face, a 960x720 region scaled down).
  std::vector<cv::Mat> images = {demo_rgb(2), demo_rgb(4), demo_rgb(6)};
  {
    cv::Mat frame;
    cv::resize(demo_rgb(3)(cv::Rect(1154 - 480, 380 - 360, 960, 720)), frame, cv::Size(640, 480), 0, 0,
               cv::INTER_AREA);
    images.push_back(frame);
  }
  std::string command = "node " + vita::test::shell_quote(
                                      (fs::path(VITA_FACE_EXPRESSION_DIR) / "tests" / "reference.js").string()) +
                        " --detect";
  std::vector<fs::path> files;
  for (std::size_t i = 0; i < images.size(); ++i) {
    const auto file = dir.path() / ("image" + std::to_string(i) + ".ppm");
    face_test::write_ppm(file, images[i]);
    files.push_back(file);
    command += " " + vita::test::shell_quote(file.string());
  }
  const auto result = vita::test::run_command(command + " 2>" + vita::test::shell_quote((dir.path() / "err").string()));
  INFO("node output (first 2000 characters):\n" << result.out.substr(0, 2000));
  REQUIRE(result.status == 0);

  std::map<std::string, nlohmann::json> reference;
  std::istringstream lines(result.out);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] != '{') continue;
    auto j = nlohmann::json::parse(line);
    if (j.contains("backend")) {
      CHECK(j["backend"] == "cpu");
      CHECK(j["minConfidence"] == 0.5);  // face-api's defaults, which SsdOptions copies
      CHECK(j["maxResults"] == 100);
      continue;
    }
    const std::string name = j["file"].get<std::string>();
    reference[name] = std::move(j);
  }
  REQUIRE(reference.size() == images.size());

  auto net = vita_face::SsdMobilenetV1::load(face_test::model_dir());
  std::size_t faces_compared = 0;
  for (std::size_t i = 0; i < images.size(); ++i) {
    CAPTURE(files[i].filename().string(), images[i].cols, images[i].rows);
    const auto& want = reference.at(files[i].string());
    const auto image = face_test::to_rgb_image(images[i]);

    const auto raw = net.forward(vita_face::ssd_preprocess(image));
    const auto want_scores = want["scores"].get<std::vector<double>>();
    REQUIRE(want_scores.size() == static_cast<std::size_t>(vita_face::kSsdAnchorCount));
    REQUIRE(raw.scores.size() == want_scores.size());
    double worst = 0;
    std::size_t worst_at = 0;
    for (std::size_t k = 0; k < want_scores.size(); ++k) {
      const double d = std::abs(raw.scores[k] - want_scores[k]);
      if (d > worst) worst = d, worst_at = k;
    }
    INFO("largest anchor score difference " << worst << " at anchor " << worst_at);
    CHECK(worst <= 1e-3);

    const auto got = net.detect(image);
    const auto& faces = want["faces"];
    REQUIRE(got.size() == faces.size());
    CHECK(!got.empty());
    for (std::size_t f = 0; f < got.size(); ++f) {
      const auto& w = faces[f];
      INFO("face " << f << ": C++ (" << got[f].x << ", " << got[f].y << ") " << got[f].width << "x" << got[f].height
                   << " score " << got[f].score << "; JavaScript " << w.dump());
      CHECK(std::abs(got[f].x - w["x"].get<double>()) <= 1.0);
      CHECK(std::abs(got[f].y - w["y"].get<double>()) <= 1.0);
      CHECK(std::abs(got[f].x + got[f].width - w["x"].get<double>() - w["width"].get<double>()) <= 1.0);
      CHECK(std::abs(got[f].y + got[f].height - w["y"].get<double>() - w["height"].get<double>()) <= 1.0);
      CHECK(std::abs(got[f].score - w["score"].get<double>()) <= 1e-3);
      ++faces_compared;
    }
  }
  // 3 + 4 + 4 faces in the photos, and at least the coachee in the frame.
  CHECK(faces_compared >= 12);
}
