// detector.face_expression through its real library (PluginRegistry -> create_node ->
// configure -> on_message), with a Context that keeps what the node publishes: boxes matched
// to their frames, crops cut in the right colour order, smoothing over frame time stamps.
#include "face_test_support.hpp"

#include "vita_face_net/circumplex.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/messages.hpp>
#include <vita/node.hpp>
#include <vita/testing.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <cmath>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nlohmann::json;

namespace {

std::shared_ptr<const vita::core::PluginLibrary> library() {
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  static const auto lib = registry.load("detector.face_expression");
  return lib;
}

class ExpressionNode {
 public:
  explicit ExpressionNode(json params = json::object()) {
    lib_ = library();
    for (const auto& spec : lib_->contract().params)
      if (!params.contains(spec.name) && !spec.required()) params[spec.name] = spec.default_value;
    node_ = lib_->create_node();
    node_->configure(vita::Params(params, lib_->data_dir()));
    node_->start(ctx);
  }
  ~ExpressionNode() {
    if (node_) node_->stop(ctx);
  }
  ExpressionNode(const ExpressionNode&) = delete;
  ExpressionNode& operator=(const ExpressionNode&) = delete;

  void send(const std::string& port, const vita::Message& m) { node_->on_message(ctx, vita::Input{port, m, 0}); }
  void frame(const cv::Mat& bgr, std::uint64_t seq, std::int64_t steady_ns) {
    vita::msg::VideoFrame f;
    f.width = bgr.cols;
    f.height = bgr.rows;
    f.stride = static_cast<int>(bgr.step[0]);
    f.format = vita::msg::PixelFormat::bgr8;
    f.pixels = vita::Blob::copy_of(bgr.data, bgr.step[0] * static_cast<std::size_t>(bgr.rows));
    auto m = f.to_message();
    m.header.seq = seq;
    m.header.steady_ns = steady_ns;
    send("frames", m);
  }
  void box(const face_test::SampleCrop& c, std::optional<std::uint64_t> frame_seq) {
    vita::msg::Event e;
    e.label = "face";
    e.probability = 0.9;
    e.data = {{"x", c.x}, {"y", c.y}, {"width", c.width}, {"height", c.height}};
    if (frame_seq) e.data["frame_seq"] = *frame_seq;
    send("faces", e.to_message());
  }

  vita::testing::RecordingContext ctx{"expression"};

 private:
  std::shared_ptr<const vita::core::PluginLibrary> lib_;
  std::shared_ptr<vita::Node> node_;
};

cv::Mat sample_bgr(int sample) {
  const auto file = face_test::face_api_dir() / "demo" / ("sample" + std::to_string(sample) + ".jpg");
  cv::Mat m = cv::imread(file.string(), cv::IMREAD_COLOR);
  REQUIRE(!m.empty());
  return m;
}

double at(const vita::msg::FeatureVector& f, const std::string& name) {
  for (std::size_t i = 0; i < f.names.size(); ++i)
    if (f.names[i] == name) return f.values[static_cast<Eigen::Index>(i)];
  FAIL("no feature " << name);
  return 0;
}

const face_test::SampleCrop& crop_looking(int sample, const char* look) {
  for (const auto& c : face_test::sample_crops())
    if (c.sample == sample && std::string(c.look) == look) return c;
  throw std::logic_error("no such crop");
}

}  // namespace

TEST_CASE("face boxes are cut from their own frame, in RGB order, and give the network's probabilities",
          "[face][expression][plugin]") {
  ExpressionNode node;
  auto net = vita::face_net::ExpressionNet::load(face_test::model_dir());
  const auto& smiling = crop_looking(1, "smiling");
  const auto& downcast = crop_looking(2, "downcast");
  const auto want_smiling = net.predict(face_test::crop(smiling));
  const auto want_downcast = net.predict(face_test::crop(downcast));

  // Frame 1 is sample1, frame 2 is sample2; the box for frame 1 comes after frame 2 arrived
  // and the box for frame 3 before its frame, as detections on other sockets can.
  node.frame(sample_bgr(1), 1, 1'000'000'000);
  node.frame(sample_bgr(2), 2, 1'100'000'000);
  node.box(smiling, 1);
  node.box(downcast, 3);
  CHECK(node.ctx.on<vita::msg::FeatureVector>("expressions").size() == 1);
  node.frame(sample_bgr(2), 3, 1'200'000'000);

  const auto out = node.ctx.on<vita::msg::FeatureVector>("expressions");
  REQUIRE(out.size() == 2);
  const std::vector<std::string> names = {"neutral",   "happy",     "sad",     "angry",  "fearful",
                                          "disgusted", "surprised", "valence", "arousal"};
  CHECK(out[0].names == names);
  for (std::size_t k = 0; k < 7; ++k) {
    CHECK(out[0].values[static_cast<Eigen::Index>(k)] == Approx(want_smiling[k]).margin(1e-9));
    CHECK(out[1].values[static_cast<Eigen::Index>(k)] == Approx(want_downcast[k]).margin(1e-9));
  }
  CHECK(at(out[0], "valence") == Approx(vita::face_net::to_affect(want_smiling).valence).margin(1e-12));
  CHECK(at(out[0], "valence") > 0.5);
  CHECK(at(out[1], "valence") < -0.5);
  REQUIRE(node.ctx.on<vita::msg::FeatureVector>("affect").size() == 2);
}

TEST_CASE("a box without frame_seq uses the latest frame, one whose frame is gone is dropped",
          "[face][expression][plugin]") {
  ExpressionNode node(json{{"frame_buffer", 2}});
  const auto& smiling = crop_looking(1, "smiling");
  for (std::uint64_t seq = 1; seq <= 4; ++seq)
    node.frame(sample_bgr(1), seq, static_cast<std::int64_t>(seq) * 100'000'000);
  node.box(smiling, 1);  // only frames 3 and 4 are kept
  CHECK(node.ctx.on<vita::msg::FeatureVector>("expressions").empty());
  node.box(smiling, std::nullopt);
  REQUIRE(node.ctx.on<vita::msg::FeatureVector>("expressions").size() == 1);
  CHECK(at(node.ctx.on<vita::msg::FeatureVector>("expressions")[0], "happy") > 0.5);
}

TEST_CASE("valence and arousal are smoothed with the configured time constant", "[face][expression][plugin]") {
  // tau = 1 s, frames 0.5 s apart: after the first (smiling) sample, each downcast one moves
  // the output by 1 - exp(-0.5) of the way.
  ExpressionNode node(json{{"smoothing_s", 1.0}});
  const auto& smiling = crop_looking(1, "smiling");
  const auto& downcast = crop_looking(2, "downcast");
  node.frame(sample_bgr(1), 1, 0);
  node.box(smiling, 1);
  for (std::uint64_t seq = 2; seq <= 4; ++seq) {
    node.frame(sample_bgr(2), seq, static_cast<std::int64_t>(seq - 1) * 500'000'000);
    node.box(downcast, seq);
  }
  const auto raw = node.ctx.on<vita::msg::FeatureVector>("expressions");
  const auto smooth = node.ctx.on<vita::msg::FeatureVector>("affect");
  REQUIRE(raw.size() == 4);
  REQUIRE(smooth.size() == 4);
  CHECK(smooth[0].names == std::vector<std::string>{"valence", "arousal"});
  double expected = at(raw[0], "valence");
  CHECK(at(smooth[0], "valence") == Approx(expected).margin(1e-12));
  const double weight = 1.0 - std::exp(-0.5);
  for (std::size_t i = 1; i < 4; ++i) {
    expected += weight * (at(raw[i], "valence") - expected);
    CHECK(at(smooth[i], "valence") == Approx(expected).margin(1e-12));
    CHECK(at(smooth[i], "valence") > at(raw[i], "valence"));  // still pulled up by the smile
  }
  CHECK(at(smooth[3], "valence") < 0);

  ExpressionNode raw_node(json{{"smoothing_s", 0.0}});
  raw_node.frame(sample_bgr(1), 1, 0);
  raw_node.box(smiling, 1);
  raw_node.frame(sample_bgr(2), 2, 1);
  raw_node.box(downcast, 2);
  CHECK(at(raw_node.ctx.on<vita::msg::FeatureVector>("affect")[1], "valence") ==
        Approx(at(raw_node.ctx.on<vita::msg::FeatureVector>("expressions")[1], "valence")));
}

TEST_CASE("whole_frame treats each frame as the face", "[face][expression][plugin]") {
  ExpressionNode node(json{{"face_source", "whole_frame"}});
  const auto& smiling = crop_looking(1, "smiling");
  cv::Mat bgr;
  cv::cvtColor(face_test::crop_mat(smiling), bgr, cv::COLOR_RGB2BGR);
  node.frame(bgr, 1, 0);
  node.box(smiling, 1);  // ignored in this mode
  const auto out = node.ctx.on<vita::msg::FeatureVector>("expressions");
  REQUIRE(out.size() == 1);
  auto net = vita::face_net::ExpressionNet::load(face_test::model_dir());
  CHECK(at(out[0], "happy") == Approx(net.predict(face_test::crop(smiling))[1]).margin(1e-9));
}

TEST_CASE("bad face input is refused with what is wrong", "[face][expression][plugin]") {
  ExpressionNode node;
  vita::msg::Event e;
  e.label = "face";
  e.data = {{"x", 1}, {"y", "top"}, {"width", 10}, {"height", 10}};
  CHECK_THROWS_WITH(node.send("faces", e.to_message()), Contains("data.y must be a number") && Contains("\"top\""));

  vita::msg::VideoFrame f;
  f.width = 100;
  f.height = 100;
  f.stride = 300;
  f.format = vita::msg::PixelFormat::bgr8;
  f.pixels = vita::Blob::from_vector(std::vector<std::byte>(1000));
  CHECK_THROWS_WITH(node.send("frames", f.to_message()), Contains("do not cover"));

  try {
    ExpressionNode missing(json{{"model_dir", "/nonexistent/model"}});
    FAIL("configure did not fail");
  } catch (const vita::ConfigError& err) {
    CHECK(err.key() == "model_dir");
    CHECK_THAT(err.what(), Contains("/nonexistent/model") && Contains("not found"));
  }
}

TEST_CASE("the model comes from the plugin's data folder, and a missing one names it and model_dir",
          "[face][expression][plugin]") {
  CHECK(fs::is_regular_file(library()->data_dir() / "face_expression_model-weights_manifest.json"));
  // A copy installed without its data: the source tree's npm package must not stand in.
  vita::test::TempDir dir;
  const fs::path plugins = dir / "lib" / "vita" / "plugins";
  fs::create_directories(plugins);
  fs::copy_file(library()->path(), plugins / library()->path().filename());
  static vita::core::PluginRegistry registry;  // outlives the error thrown by the library's code
  const auto copy = registry.load_file(plugins / library()->path().filename());
  json params = json::object();
  for (const auto& spec : copy->contract().params)
    if (!spec.required()) params[spec.name] = spec.default_value;
  auto node = copy->create_node();
  try {
    node->configure(vita::Params(params, copy->data_dir()));
    FAIL("configure accepted a missing model");
  } catch (const vita::ConfigError& e) {
    CHECK(e.key() == "model_dir");
    CHECK_THAT(e.what(), Contains(copy->data_dir().string()) && Contains("set model_dir"));
  }
}
