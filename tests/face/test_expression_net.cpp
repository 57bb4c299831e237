// The C++ face expression network against the published test vectors of face-api's
// FaceExpressionNet (docs: /work/shared/reference/formats.md section 3.7, computed with
// tfjs's CPU backend on the same weights), and its weight loader on good and bad files.
#include "face_test_support.hpp"

#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cstring>
#include <fstream>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using vita::face_net::Expressions;

namespace {

// Pattern image P(H, W): pixel (y, x, c) = (3x + 5y + 7c) mod 256.
vita::face_net::RgbImage pattern(int height, int width) {
  vita::face_net::RgbImage im;
  im.width = width;
  im.height = height;
  im.pixels.resize(static_cast<std::size_t>(width) * height * 3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < 3; ++c)
        im.pixels[(static_cast<std::size_t>(y) * width + x) * 3 + c] =
            static_cast<float>((3 * x + 5 * y + 7 * c) % 256);
  return im;
}

void require_close(const Expressions& got, const Expressions& want, double tolerance) {
  for (std::size_t k = 0; k < want.size(); ++k) {
    INFO(vita::face_net::kExpressionLabels[k] << ": got " << got[k] << ", want " << want[k]);
    CHECK(std::abs(got[k] - want[k]) <= tolerance);
  }
}

vita::face_net::ExpressionNet& shared_net() {
  static vita::face_net::ExpressionNet net = vita::face_net::ExpressionNet::load(face_test::model_dir());
  return net;
}

}  // namespace

TEST_CASE("the weight loader dequantises uint8 weights as q * scale + min", "[face][expression]") {
  const auto w =
      vita::face_net::load_weights_manifest(face_test::model_dir() / "face_expression_model-weights_manifest.json");
  REQUIRE(w.size() == 49);
  const auto& filters = w.at("dense0/conv0/filters");
  REQUIRE(filters.shape == std::vector<int>{3, 3, 3, 32});
  CHECK(filters.values[0] == Approx(-0.017379).margin(1e-6));
  CHECK(filters.values[1] == Approx(-0.069516).margin(1e-6));
  CHECK(filters.values[2] == Approx(0.393925).margin(1e-6));
  const auto& bias = w.at("dense0/conv0/bias");
  CHECK(bias.values[0] == Approx(-0.248096).margin(1e-6));
  CHECK(bias.values[1] == Approx(-0.250596).margin(1e-6));
  CHECK(bias.values[2] == Approx(-0.052940).margin(1e-6));
  const auto& fc = w.at("fc/weights");
  REQUIRE(fc.shape == std::vector<int>{256, 7});
  CHECK(fc.values[0] == Approx(0.024171).margin(1e-6));
  CHECK(fc.values[1] == Approx(0.217542).margin(1e-6));
  CHECK(fc.values[2] == Approx(0.096686).margin(1e-6));
  const auto& fc_bias = w.at("fc/bias");
  CHECK(fc_bias.values[0] == Approx(0.212221).margin(1e-6));
  CHECK(fc_bias.values[1] == Approx(-0.084741).margin(1e-6));
  CHECK(fc_bias.values[2] == Approx(-0.009683).margin(1e-6));
}

TEST_CASE("the network reproduces face-api's test vectors", "[face][expression]") {
  auto& net = shared_net();
  struct Vector {
    int height, width;
    std::array<float, 4> features;
    Expressions probabilities;
  };
  const std::vector<Vector> vectors = {
      {112,
       112,
       {3.579083f, 0.092140f, 0.0f, 0.578217f},
       {0.113240, 0.005225, 0.001608, 0.002245, 0.019403, 0.000248, 0.858032}},
      {100,
       80,
       {3.095108f, 0.0f, 0.0f, 0.900252f},
       {0.558791, 0.011240, 0.225135, 0.001042, 0.002719, 0.008197, 0.192876}},
      {101,
       80,
       {3.982871f, 0.0f, 0.0f, 0.634023f},
       {0.691171, 0.005399, 0.184725, 0.002700, 0.004576, 0.001633, 0.109796}},
      {70,
       96,
       {3.249865f, 0.058460f, 0.0f, 0.076962f},
       {0.312679, 0.005440, 0.020362, 0.002075, 0.001548, 0.001954, 0.655941}},
  };
  for (const auto& v : vectors) {
    INFO("P(" << v.height << "," << v.width << ")");
    std::vector<float> features;
    const auto p = net.predict_input(vita::face_net::preprocess(pattern(v.height, v.width)), &features);
    REQUIRE(features.size() == 256);
    for (int i = 0; i < 4; ++i) CHECK(features[i] == Approx(v.features[i]).margin(1e-5));
    require_close(p, v.probabilities, 2e-6);
  }

  vita::face_net::RgbImage gray;
  gray.width = gray.height = 112;
  gray.pixels.assign(112 * 112 * 3, 128.0f);
  require_close(net.predict(gray), {0.770530, 0.109715, 0.026733, 0.044478, 0.000432, 0.036720, 0.011392}, 2e-6);
}

TEST_CASE("preprocessing pads to a centred square, the odd pixel after, then normalises", "[face][expression]") {
  // 112 wide, 111 high: one zero row, after the image (Math.round(0.5) = 1), no resize.
  vita::face_net::RgbImage im;
  im.width = 112;
  im.height = 111;
  im.pixels.assign(112 * 111 * 3, 255.0f);
  const auto input = vita::face_net::preprocess(im);
  REQUIRE(input.size() == 112 * 112 * 3);
  CHECK(input[0] == Approx((255.0 - 122.782) / 255.0).margin(1e-6));
  const std::size_t last_row = 111 * 112 * 3;
  CHECK(input[last_row + 0] == Approx(-122.782 / 255.0).margin(1e-6));
  CHECK(input[last_row + 1] == Approx(-117.001 / 255.0).margin(1e-6));
  CHECK(input[last_row + 2] == Approx(-104.298 / 255.0).margin(1e-6));

  vita::face_net::RgbImage bad;
  bad.width = 4;
  bad.height = 4;
  bad.pixels.resize(10);
  CHECK_THROWS_WITH(vita::face_net::preprocess(bad), Contains("4x4") && Contains("got 10"));
}

TEST_CASE("an off-by-one dequantisation of one tensor moves the probabilities beyond 1e-3", "[face][expression]") {
  // The reference comparison (test_expression_reference.cpp) allows 1e-3. Reading q + 1 for q
  // in a single pointwise tensor of the third block (one quantisation step on each of its
  // weights) must already exceed that on real faces, or that tolerance could hide a wrong layer.
  const auto manifest_file = face_test::model_dir() / "face_expression_model-weights_manifest.json";
  auto weights = vita::face_net::load_weights_manifest(manifest_file);
  double scale = 0;
  const auto manifest = nlohmann::json::parse(std::ifstream(manifest_file));
  for (const auto& w : manifest[0]["weights"])
    if (w["name"] == "dense2/conv2/pointwise_filter") scale = w["quantization"]["scale"].get<double>();
  REQUIRE(scale > 0);
  for (float& v : weights.at("dense2/conv2/pointwise_filter").values) v += static_cast<float>(scale);
  auto perturbed = vita::face_net::ExpressionNet::from_weights(std::move(weights));
  auto& net = shared_net();
  double worst = 0;
  for (const auto& c : face_test::sample_crops()) {
    const auto crop = face_test::crop(c);
    const auto want = net.predict(crop), got = perturbed.predict(crop);
    for (std::size_t k = 0; k < got.size(); ++k) worst = std::max(worst, std::abs(got[k] - want[k]));
  }
  INFO("largest probability change " << worst);
  CHECK(worst > 1e-3);
}

TEST_CASE("bad model files are refused with the file and the entry at fault", "[face][expression]") {
  vita::test::TempDir dir;
  const fs::path source = face_test::model_dir();
  const fs::path manifest_name = "face_expression_model-weights_manifest.json";
  auto manifest = nlohmann::json::parse(std::ifstream(source / manifest_name));
  auto write = [&](const nlohmann::json& m) {
    std::ofstream(dir.path() / manifest_name) << m.dump();
    return dir.path() / manifest_name;
  };
  fs::copy_file(source / "face_expression_model.bin", dir.path() / "face_expression_model.bin");

  SECTION("missing folder") {
    CHECK_THROWS_WITH(vita::face_net::ExpressionNet::load(dir.path() / "nowhere"),
                      Contains("nowhere") && Contains("not found"));
  }
  SECTION("not JSON") {
    std::ofstream(dir.path() / manifest_name) << "[{\"paths\": ";
    CHECK_THROWS_WITH(vita::face_net::ExpressionNet::load(dir.path()),
                      Contains(manifest_name.string()) && Contains("not JSON"));
  }
  SECTION("truncated shard") {
    write(manifest);
    fs::resize_file(dir.path() / "face_expression_model.bin", 1000);
    CHECK_THROWS_WITH(vita::face_net::ExpressionNet::load(dir.path()),
                      Contains("weight 'dense0/conv1/depthwise_filter'") && Contains("needs bytes 992..1280") &&
                          Contains("hold 1000"));
  }
  SECTION("missing shard") {
    manifest[0]["paths"][0] = "elsewhere.bin";
    write(manifest);
    CHECK_THROWS_WITH(vita::face_net::ExpressionNet::load(dir.path()),
                      Contains("elsewhere.bin") && Contains("cannot open"));
  }
  SECTION("unknown quantisation") {
    manifest[0]["weights"][0]["quantization"]["dtype"] = "int4";
    write(manifest);
    CHECK_THROWS_WITH(vita::face_net::ExpressionNet::load(dir.path()),
                      Contains("weight 'dense0/conv0/filters'") && Contains("\"int4\""));
  }
  SECTION("a shape the network does not have") {
    // Same byte count, another layout: fc/weights as [7, 256].
    for (auto& w : manifest[0]["weights"])
      if (w["name"] == "fc/weights") w["shape"] = {7, 256};
    write(manifest);
    CHECK_THROWS_WITH(vita::face_net::ExpressionNet::load(dir.path()),
                      Contains(manifest_name.string()) && Contains("'fc/weights' has shape [7,256], expected [256,7]"));
  }
  SECTION("a missing entry") {
    auto& weights = manifest[0]["weights"];
    weights.erase(weights.end() - 1);  // fc/bias; its 28 bytes are then left over
    write(manifest);
    CHECK_THROWS_WITH(vita::face_net::ExpressionNet::load(dir.path()),
                      Contains("hold 329468 bytes but the entries describe 329440"));
  }
}
