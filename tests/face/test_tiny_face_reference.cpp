// The C++ tiny face detector against face-api's own JavaScript: the same images (face-api's demo
// photos, a 640x480 camera-sized frame cut from one, and regions cut around single faces as the
// tracker scans them, written as PPM so both sides read identical pixels) go through
// reference.js --tiny in Node (faceapi.detectAllFaces with TinyFaceDetectorOptions, tfjs cpu
// backend) and through vita::face_net::TinyFaceDetector, at the input sizes detector.face uses (512
// for whole frames, 160 for tracked regions) and face-api's default 416. Tolerances: every value
// of the raw output grid within 1e-3, the same boxes after suppression, each edge within 1 px
// and each score within 1e-3.
#include "node_reference.hpp"

#include "vita_face_net/tiny_face_detector.hpp"

#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

namespace {

// Runs reference.js --tiny on the images and compares each with the C++ detector; returns the
// number of faces compared.
std::size_t compare_with_node(const std::vector<cv::Mat>& images, int input_size, double score_threshold,
                              vita::face_net::TinyFaceDetector& net) {
  vita::test::TempDir dir;
  const auto node = face_test::run_reference_js(
      "--tiny --input-size " + std::to_string(input_size) + " --score-threshold " + std::to_string(score_threshold),
      images, dir.path());
  CHECK(node.settings["backend"] == "cpu");
  CHECK(node.settings["inputSize"] == input_size);
  const auto& files = node.files;

  vita::face_net::TinyFaceOptions options;
  options.input_size = input_size;
  options.score_threshold = score_threshold;
  std::size_t faces_compared = 0;
  for (std::size_t i = 0; i < images.size(); ++i) {
    CAPTURE(input_size, files[i].filename().string(), images[i].cols, images[i].rows);
    const auto& want = node.images[i];
    const auto image = face_test::to_rgb_image(images[i]);

    const auto raw = net.forward(vita::face_net::tiny_face_preprocess(image, input_size), input_size);
    const auto want_grid = want["grid"].get<std::vector<double>>();
    REQUIRE(want["cells"].get<int>() == vita::face_net::tiny_face_cells(input_size));
    REQUIRE(raw.cells == vita::face_net::tiny_face_cells(input_size));
    REQUIRE(raw.grid.size() == want_grid.size());
    double worst = 0;
    std::size_t worst_at = 0;
    for (std::size_t k = 0; k < want_grid.size(); ++k) {
      const double d = std::abs(raw.grid[k] - want_grid[k]);
      if (d > worst) worst = d, worst_at = k;
    }
    INFO("largest output difference " << worst << " at value " << worst_at);
    CHECK(worst <= 1e-3);

    const auto got = net.detect(image, options);
    const auto& faces = want["faces"];
    REQUIRE(got.size() == faces.size());
    faces_compared += face_test::check_boxes_match_node(got, faces);
  }
  return faces_compared;
}

}  // namespace

TEST_CASE("the C++ tiny face detector matches face-api's detectAllFaces: output 1e-3, boxes 1 px",
          "[face][tiny][node]") {
  auto net = vita::face_net::TinyFaceDetector::load(face_test::model_dir());

  SECTION("whole photos and a camera frame at 512 (detector.face's input_size) and 416 (face-api's)") {
    // Two photos with turned and bowed faces, a taller one (other padding), and a 640x480
    // frame as a camera gives (sample3's middle face, a 960x720 region scaled down).
    std::vector<cv::Mat> images = {face_test::demo_rgb(2), face_test::demo_rgb(4), face_test::demo_rgb(6)};
    cv::Mat frame;
    cv::resize(face_test::demo_rgb(3)(cv::Rect(1154 - 480, 380 - 360, 960, 720)), frame, cv::Size(640, 480), 0, 0,
               cv::INTER_AREA);
    images.push_back(frame);
    // 3 + 4 + 4 faces in the photos at 512 and 0.3, and at least the coachee in the frame.
    CHECK(compare_with_node(images, 512, 0.3, net) >= 12);
    CHECK(compare_with_node(images, 416, 0.5, net) >= 8);
  }
  SECTION("regions around single faces at 160 (detector.face's region_input_size)") {
    // The tracker's regions: a face box grown by half its size on every side (one at the
    // photo's top edge, clipped), taller than wide and wider than tall.
    const std::vector<cv::Mat> images = {face_test::demo_rgb(2)(cv::Rect(1300, 0, 560, 520)).clone(),
                                         face_test::demo_rgb(4)(cv::Rect(120, 110, 480, 470)).clone(),
                                         face_test::demo_rgb(5)(cv::Rect(620, 0, 520, 460)).clone()};
    CHECK(compare_with_node(images, 160, 0.3, net) >= 3);
  }
}

TEST_CASE("the tiny face detector refuses bad input sizes and thresholds and names a bad model", "[face][tiny]") {
  CHECK(vita::face_net::tiny_face_cells(416) == 13);
  CHECK(vita::face_net::tiny_face_cells(512) == 16);
  CHECK(vita::face_net::tiny_face_cells(160) == 5);
  vita::face_net::RgbImage image;
  image.width = image.height = 64;
  image.pixels.assign(64 * 64 * 3, 128.0f);
  CHECK_THROWS_WITH(vita::face_net::tiny_face_preprocess(image, 100), Catch::Matchers::Contains("100"));
  auto net = vita::face_net::TinyFaceDetector::load(face_test::model_dir());
  vita::face_net::TinyFaceOptions options;
  options.score_threshold = 0;
  CHECK_THROWS_WITH(net.detect(image, options), Catch::Matchers::Contains("score_threshold"));
  options.score_threshold = 0.5;
  options.input_size = 0;
  CHECK_THROWS_WITH(net.detect(image, options), Catch::Matchers::Contains("input_size"));
  CHECK_THROWS_WITH(vita::face_net::TinyFaceDetector::load("/nonexistent/face-api"),
                    Catch::Matchers::Contains("/nonexistent/face-api/tiny_face_detector_model-weights_manifest.json"));
  // A manifest of another network (the SSD's) names the first weight the tiny detector misses.
  std::map<std::string, vita::face_net::Tensor> wrong;
  wrong["conv0/filters"] = {{3, 3, 3, 32}, std::vector<float>(3 * 3 * 3 * 32)};
  CHECK_THROWS_WITH(vita::face_net::TinyFaceDetector::from_weights(wrong), Catch::Matchers::Contains("conv0/filters"));
}
