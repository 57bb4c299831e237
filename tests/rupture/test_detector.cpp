// detector.rupture, the real plugin, fed per-second feature streams as the features nodes
// publish them: one probability per window, the windows the training data has, the model's
// probabilities, rupture events from the threshold on, and a missing modality said so.
#include <vita/core/plugin_registry.hpp>
#include <vita/testing.hpp>
#include <vita/vita.hpp>
#include <vita_rupture/synth.hpp>
#include <vita_rupture/windows.hpp>
#include <vita_seqnn/fusion.hpp>
#include <vita_seqnn/model_file.hpp>
#include <vita_seqnn/train.hpp>

#include <catch2/catch.hpp>
#include <vita_test/plugin_node.hpp>
#include <vita_test/temp_dir.hpp>

namespace fs = std::filesystem;
namespace r = vita::rupture;
namespace nn = vita::seqnn;
using nlohmann::json;
using vita::test::TempDir;

namespace {

// A small network trained for a few epochs on synthetic windows of one modality: good enough
// to give probabilities that differ from window to window.
nn::Network trained(const std::vector<r::Window>& windows, bool audio, std::uint64_t seed) {
  std::vector<nn::Sequence> x;
  std::vector<int> y;
  for (const auto& w : windows) {
    x.push_back(audio ? w.audio : w.face);
    y.push_back(w.label);
  }
  nn::Architecture arch;
  arch.inputs = static_cast<int>(x.front().cols());
  arch.hidden = 6;
  nn::Network net(arch, seed);
  Eigen::MatrixXd all(static_cast<Eigen::Index>(x.size()) * x.front().rows(), x.front().cols());
  for (std::size_t i = 0; i < x.size(); ++i)
    all.middleRows(static_cast<Eigen::Index>(i) * x[i].rows(), x[i].rows()) = x[i];
  const Eigen::RowVectorXd mean = all.colwise().mean();
  const Eigen::RowVectorXd sd = ((all.rowwise() - mean).array().square().colwise().mean().sqrt() + 1e-9).matrix();
  net.set_inputs(audio ? r::audio_names() : r::face_names());
  net.set_normalisation(mean, sd);
  nn::FitOptions options;
  options.max_epochs = 3;
  options.validation_fraction = 0;
  options.class_weights = nn::balanced_class_weights(y);
  nn::fit(net, x, y, options);
  return net;
}

struct Fixture {
  TempDir dir;
  std::vector<r::Recording> recordings = r::synthesize({41, 3, 4, 3, 1});
  fs::path model_file;
  nn::Model model;

  explicit Fixture(double threshold) {
    const auto windows = r::make_windows(recordings);
    model.networks.push_back({"audio", trained(windows, true, 3)});
    model.networks.push_back({"face", trained(windows, false, 4)});
    model.metadata = {{"fusion", "late"},
                      {"window", {{"length_s", 10}, {"overlap_s", 3}}},
                      {"threshold", threshold},
                      {"synthetic", true}};
    model_file = dir.path() / "rupture.vitaseqn";
    nn::save_model(model_file, model);
  }

  std::shared_ptr<vita::Node> node(const json& params = json::object()) {
    static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
    json all = {{"model", model_file.string()}};
    all.update(params);
    return vita::test::configured_node(registry, "detector.rupture", all);
  }
};

// Feeds a recording's rows as the features nodes would publish them (the voice vector with its
// stream time and frame count first, then the 25 descriptors and a summary the model does not
// use; the face's 35), stamped at the row's time after `origin`.
void feed(vita::Node& node, vita::Context& ctx, const r::Recording& rec, bool with_face) {
  std::vector<std::string> voice = {"t_s", "frames"};
  for (const auto& n : r::audio_names()) voice.push_back(n);
  voice.push_back("Loudness_sma3_voicedMean");
  const std::int64_t origin = 1'000'000'000'000;
  for (std::size_t i = 0; i < rec.rows(); ++i) {
    const auto row = static_cast<Eigen::Index>(i);
    const auto stamp = origin + static_cast<std::int64_t>(rec.time_s[i] * 1e9);
    if (rec.has_audio[i]) {
      vita::msg::FeatureVector f;
      f.names = voice;
      f.values.resize(static_cast<Eigen::Index>(voice.size()));
      f.values << rec.time_s[i], 100, rec.audio.row(row).transpose(), 0.5;
      f.header.steady_ns = stamp;
      node.on_message(ctx, vita::Input{"audio", f.to_message()});
    }
    if (with_face && rec.has_face[i]) {
      vita::msg::FeatureVector f;
      f.names = r::face_names();
      f.values = rec.face.row(row).transpose();
      f.header.steady_ns = stamp + 20'000'000;  // the camera's chain answers a little later
      node.on_message(ctx, vita::Input{"face", f.to_message()});
    }
  }
}

std::vector<vita::msg::Event> published(const vita::testing::RecordingContext& ctx, const std::string& port) {
  std::vector<vita::msg::Event> out;
  for (const auto& [on, message] : ctx.published)
    if (on == port) out.push_back(vita::msg::Event::from_message(message));
  return out;
}

}  // namespace

TEST_CASE("detector.rupture publishes the model's late-fused probability for each window of the streams",
          "[rupture][detector]") {
  Fixture fx(0.5);
  const r::Recording& rec = fx.recordings[1];
  auto node = fx.node();
  vita::testing::RecordingContext ctx;
  node->start(ctx);
  feed(*node, ctx, rec, true);

  // The windows of the same recording cut offline, but for the last (the stream has not ended).
  r::Recording unlabelled = rec;
  std::fill(unlabelled.label.begin(), unlabelled.label.end(), 0);
  const auto windows = r::make_windows(r::resample(unlabelled));
  const auto probabilities = published(ctx, "probability");
  REQUIRE(probabilities.size() >= windows.size() - 1);
  REQUIRE(probabilities.size() <= windows.size());
  const nn::Predictor audio(fx.model.network("audio")), face(fx.model.network("face"));
  std::size_t over = 0, without_face = 0;
  for (std::size_t i = 0; i < probabilities.size(); ++i) {
    INFO("window " << i);
    const auto& e = probabilities[i];
    const auto& w = windows[i];
    CHECK(e.label == "rupture_probability");
    // Stamps count from the first vector, the recording's first row.
    CHECK(e.data["start_s"].get<double>() == Approx(w.start_s - std::floor(rec.time_s.front())));
    CHECK(e.data["end_s"].get<double>() == Approx(e.data["start_s"].get<double>() + 10));
    const std::optional<double> pa = audio.predict(w.audio);
    const std::optional<double> pf = w.has_face ? std::optional<double>(face.predict(w.face)) : std::nullopt;
    CHECK(e.probability == Approx(*nn::fuse_late(pa, pf, {})).margin(1e-12));
    CHECK(e.data["inputs"] == (w.has_face ? "both" : "audio"));
    CHECK(e.data["p_face"].is_null() == !w.has_face);
    without_face += w.has_face ? 0 : 1;
    over += e.probability >= 0.5 ? 1 : 0;
  }
  // The rupture events are the windows from the threshold on.
  const auto ruptures = published(ctx, "rupture");
  CHECK(ruptures.size() == over);
  for (const auto& e : ruptures) CHECK(e.probability >= 0.5);
  // What the streams should exercise: probabilities on both sides of 0.5 would make the count
  // above say something; report them when they do not.
  INFO(over << " of " << probabilities.size() << " windows over 0.5; " << without_face << " without a face");
  CHECK(over > 0);
  CHECK(over < probabilities.size());
  // The model is synthetic, and the node says so.
  bool warned = false;
  for (const auto& l : ctx.log_lines()) warned |= l.text.find("SYNTHETIC") != std::string::npos;
  CHECK(warned);
}

TEST_CASE("detector.rupture: without a face, the voice's model alone, and the output says so", "[rupture][detector]") {
  Fixture fx(0.5);
  auto node = fx.node({{"threshold", 0.0}, {"grace_s", 1.0}});
  vita::testing::RecordingContext ctx;
  node->start(ctx);
  feed(*node, ctx, fx.recordings[0], false);
  const auto probabilities = published(ctx, "probability");
  REQUIRE(probabilities.size() > 25);  // 4 minutes: 33 windows
  for (const auto& e : probabilities) {
    CHECK(e.data["inputs"] == "audio");
    CHECK(e.data["p_face"].is_null());
    CHECK(e.probability == Approx(e.data["p_audio"].get<double>()));
  }
  // Threshold 0: every window is a rupture.
  CHECK(published(ctx, "rupture").size() == probabilities.size());
}

TEST_CASE("detector.rupture refuses a model file it cannot use, naming the file and why", "[rupture][detector]") {
  Fixture fx(0.5);
  auto refusal = [&](const nn::Model& m) {
    nn::save_model(fx.model_file, m);
    try {
      fx.node();
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  nn::Model no_fusion = fx.model;
  no_fusion.metadata.erase("fusion");
  CHECK_THAT(refusal(no_fusion), Catch::Contains("rupture.vitaseqn") && Catch::Contains("metadata.fusion"));
  nn::Model early = fx.model;
  early.metadata["fusion"] = "early";
  CHECK_THAT(refusal(early), Catch::Contains("rupture.vitaseqn") && Catch::Contains("early"));
  nn::Model bad_window = fx.model;
  bad_window.metadata["window"] = {{"length_s", 10}, {"overlap_s", 10}};
  CHECK_THAT(refusal(bad_window), Catch::Contains("metadata.window") && Catch::Contains("overlap_s"));
  std::ofstream(fx.model_file) << "not a model";
  try {
    fx.node();
    FAIL("accepted");
  } catch (const vita::ConfigError& e) {
    CHECK(e.key() == "model");
    CHECK_THAT(e.what(), Catch::Contains("rupture.vitaseqn"));
  }
}

TEST_CASE("detector.rupture without a model file loads the shipped synthetic model, and says it is synthetic",
          "[rupture][detector]") {
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  auto node = vita::test::configured_node(registry, "detector.rupture", json::object());
  vita::testing::RecordingContext ctx;
  node->start(ctx);
  bool warned = false;
  for (const auto& l : ctx.log_lines()) warned |= l.text.find("SYNTHETIC") != std::string::npos;
  CHECK(warned);
  // It runs on the synthetic set's streams (another seed than it was trained on) and finds
  // some of their ruptures, not every window.
  const auto recordings = r::synthesize({77, 4, 10, 4, 1});
  std::size_t windows = 0, ruptures = 0;
  for (const auto& rec : recordings) {
    vita::testing::RecordingContext c;
    auto n = vita::test::configured_node(registry, "detector.rupture", json::object());
    n->start(c);
    feed(*n, c, rec, true);
    windows += published(c, "probability").size();
    ruptures += published(c, "rupture").size();
  }
  INFO(ruptures << " ruptures in " << windows << " windows");
  CHECK(windows > 300);
  CHECK(ruptures > 0);
  CHECK(ruptures < windows / 4);
}
