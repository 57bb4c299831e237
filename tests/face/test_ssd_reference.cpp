// The C++ SSD MobileNet v1 face detector against face-api's own JavaScript: the same images
// (face-api's demo photos, and a 640x480 camera-sized frame cut from one, written as PPM so
// both sides read identical pixels) go through reference.js --detect in Node
// (faceapi.detectAllFaces with SsdMobilenetv1Options, tfjs cpu backend) and through
// vita::face_net::SsdMobilenetV1. Tolerances: every anchor's score within 1e-3, the same boxes after
// suppression, each edge within 1 px and each score within 1e-3.
#include "node_reference.hpp"

#include "vita_face_net/ssd_mobilenet.hpp"

#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

TEST_CASE("the C++ SSD MobileNet v1 matches face-api's detectAllFaces: scores 1e-3, boxes 1 px", "[face][ssd][node]") {
  vita::test::TempDir dir;
  // Two photos with turned and bowed faces, a taller one (other padding), and a 640x480
  // frame as a camera gives (sample3's middle face, a 960x720 region scaled down).
  std::vector<cv::Mat> images = {face_test::demo_rgb(2), face_test::demo_rgb(4), face_test::demo_rgb(6)};
  {
    cv::Mat frame;
    cv::resize(face_test::demo_rgb(3)(cv::Rect(1154 - 480, 380 - 360, 960, 720)), frame, cv::Size(640, 480), 0, 0,
               cv::INTER_AREA);
    images.push_back(frame);
  }
  const auto node = face_test::run_reference_js("--detect", images, dir.path());
  CHECK(node.settings["backend"] == "cpu");
  CHECK(node.settings["minConfidence"] == 0.5);  // face-api's defaults, which SsdOptions copies
  CHECK(node.settings["maxResults"] == 100);
  const auto& files = node.files;

  auto net = vita::face_net::SsdMobilenetV1::load(face_test::model_dir());
  std::size_t faces_compared = 0;
  for (std::size_t i = 0; i < images.size(); ++i) {
    CAPTURE(files[i].filename().string(), images[i].cols, images[i].rows);
    const auto& want = node.images[i];
    const auto image = face_test::to_rgb_image(images[i]);

    const auto raw = net.forward(vita::face_net::ssd_preprocess(image));
    const auto want_scores = want["scores"].get<std::vector<double>>();
    REQUIRE(want_scores.size() == static_cast<std::size_t>(vita::face_net::kSsdAnchorCount));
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
    faces_compared += face_test::check_boxes_match_node(got, faces);
  }
  // 3 + 4 + 4 faces in the photos, and at least the coachee in the frame.
  CHECK(faces_compared >= 12);
}
