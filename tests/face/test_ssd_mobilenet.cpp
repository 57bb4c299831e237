// vita::face_net::SsdMobilenetV1 without Node: its model errors, face-api's suppression rule, and
// the input it builds (padding at the right or bottom, -1..1).
#include "face_test_support.hpp"

#include "vita_face_net/ssd_mobilenet.hpp"

#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <fstream>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;

TEST_CASE("SSD model errors name the manifest and the weight", "[face][ssd]") {
  vita::test::TempDir dir;
  SECTION("a folder without the model") {
    try {
      vita::face_net::SsdMobilenetV1::load(dir.path());
      FAIL("loaded");
    } catch (const vita::face_net::ModelError& e) {
      CHECK_THAT(e.what(), Contains((dir.path() / vita::face_net::kSsdManifest).string()));
      CHECK_THAT(e.what(), Contains("not found"));
    }
  }
  SECTION("a weight of the wrong shape") {
    auto weights = vita::face_net::load_weights_manifest(face_test::model_dir() / vita::face_net::kSsdManifest);
    weights["MobilenetV1/Conv2d_7_pointwise/weights"].shape = {1, 1, 512, 256};
    try {
      vita::face_net::SsdMobilenetV1::from_weights(weights);
      FAIL("accepted");
    } catch (const vita::face_net::ModelError& e) {
      CHECK_THAT(e.what(), Contains("MobilenetV1/Conv2d_7_pointwise/weights"));
      CHECK_THAT(e.what(), Contains("[1,1,512,512]"));
    }
  }
  SECTION("a missing anchor table") {
    auto weights = vita::face_net::load_weights_manifest(face_test::model_dir() / vita::face_net::kSsdManifest);
    weights.erase("Output/extra_dim");
    CHECK_THROWS_WITH(vita::face_net::SsdMobilenetV1::from_weights(weights), Contains("Output/extra_dim"));
  }
  SECTION("options outside face-api's ranges") {
    auto net = vita::face_net::SsdMobilenetV1::load(face_test::model_dir());
    vita::face_net::RgbImage image{8, 8, std::vector<float>(8 * 8 * 3, 100.0f)};
    vita::face_net::SsdOptions zero;
    zero.min_confidence = 0;
    CHECK_THROWS_WITH(net.detect(image, zero), Contains("min_confidence"));
    vita::face_net::SsdOptions none;
    none.max_results = 0;
    CHECK_THROWS_WITH(net.detect(image, none), Contains("max_results"));
  }
}

TEST_CASE("SSD suppression keeps the best of overlapping boxes, above the threshold, at most max_results",
          "[face][ssd]") {
  // [ymin, xmin, ymax, xmax]: 0 and 1 overlap by IoU 0.78, 2 overlaps 1 by 0.45 and 0 by 1/3,
  // 3 is alone, 4 is below the score threshold, 5 exactly at it (kept only when above).
  const std::vector<std::array<float, 4>> boxes = {{0.0f, 0.0f, 0.4f, 0.4f}, {0.0f, 0.05f, 0.4f, 0.45f},
                                                   {0.0f, 0.2f, 0.4f, 0.6f}, {0.7f, 0.7f, 0.9f, 0.9f},
                                                   {0.5f, 0.0f, 0.6f, 0.1f}, {0.5f, 0.5f, 0.6f, 0.6f}};
  const std::vector<float> scores = {0.8f, 0.9f, 0.7f, 0.6f, 0.4f, 0.5f};
  CHECK(vita::face_net::ssd_non_max_suppression(boxes, scores, 100, 0.5, 0.5) == std::vector<std::size_t>{1, 2, 3});
  // With an IoU limit above 0.78, box 0 survives beside box 1.
  CHECK(vita::face_net::ssd_non_max_suppression(boxes, scores, 100, 0.8, 0.5) == std::vector<std::size_t>{1, 0, 2, 3});
  CHECK(vita::face_net::ssd_non_max_suppression(boxes, scores, 2, 0.5, 0.5) == std::vector<std::size_t>{1, 2});
  CHECK(vita::face_net::ssd_non_max_suppression(boxes, scores, 100, 0.5, 0.45) == std::vector<std::size_t>{1, 2, 3, 5});
  CHECK_THROWS_AS(vita::face_net::ssd_non_max_suppression(boxes, {0.5f}, 100, 0.5, 0.5), std::invalid_argument);
}

TEST_CASE("SSD input: padded at the right or bottom with zeros, scaled to -1..1", "[face][ssd]") {
  // A 4x2 white image: the lower half of the 4x4 square is padding (-1), the upper half 1.
  vita::face_net::RgbImage image{4, 2, std::vector<float>(4 * 2 * 3, 255.0f)};
  const auto input = vita::face_net::ssd_preprocess(image);
  REQUIRE(input.size() == static_cast<std::size_t>(vita::face_net::kSsdInputSide) * vita::face_net::kSsdInputSide * 3);
  auto at = [&](int y, int x) { return input[(static_cast<std::size_t>(y) * vita::face_net::kSsdInputSide + x) * 3]; };
  CHECK(at(0, 0) == Approx(1.0f));
  CHECK(at(100, 500) == Approx(1.0f));
  CHECK(at(400, 10) == Approx(-1.0f));
  CHECK(at(511, 511) == Approx(-1.0f));
}
