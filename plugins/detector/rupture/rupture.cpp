// detector.rupture: interaction ruptures from the coachee's voice and face, live. The per-second
// audio and face features are cut into the windows the model was trained on (vita_rupture's
// LiveWindows: the same resampling and rules as the training data), and at every stride the
// model's probability is published, and a `rupture` event when it reaches the threshold.
// Precision first, as the paper chose: the threshold is the model's unless the node says.
#include <vita/vita.hpp>
#include <vita_rupture/data.hpp>
#include <vita_rupture/live.hpp>
#include <vita_seqnn/fusion.hpp>
#include <vita_seqnn/model_file.hpp>

#include <cmath>
#include <map>
#include <optional>

namespace {

namespace fs = std::filesystem;
namespace rupture = vita::rupture;
namespace seqnn = vita::seqnn;
using nlohmann::json;

// Trained by `vita train-rupture` on `vita rupture-data synth`'s set (model/README.md says how).
const char* const kShippedModel = "rupture-synthetic.vitaseqn";

// The names a per-second vector's values are taken by, in the model's order: the first vector
// of a port sets the columns, a vector with other names sets them again.
struct Columns {
  std::vector<std::string> names;  // of the vectors the index was made for
  std::vector<Eigen::Index> at;    // the position in such a vector of each wanted feature
  std::string missing;             // a wanted name the vectors do not have

  void index(const std::vector<std::string>& have, const std::vector<std::string>& wanted) {
    names = have;
    at.clear();
    missing.clear();
    for (const auto& w : wanted) {
      const auto it = std::find(have.begin(), have.end(), w);
      if (it == have.end()) {
        missing = w;
        return;
      }
      at.push_back(static_cast<Eigen::Index>(it - have.begin()));
    }
  }
};

class RuptureDetector final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.rupture", vita::Kind::detector,
                     "Interaction ruptures from 10 s windows of voice and face features (the paper's detector)");
    c.optional_input("audio", "features",
                     "Per-second voice features with the 25 eGeMAPS descriptors under openSMILE's names "
                     "(detector.speech_features' `seconds`)");
    c.optional_input("face", "features",
                     "Per-second face features with OpenFace's 35 action-unit names (detector.face_action's "
                     "`per_second`)");
    c.output("probability", "event",
             "label rupture_probability, one per window: probability, data {start_s, end_s, inputs (both, audio, "
             "face or none), p_audio, p_face, threshold}");
    c.output("rupture", "event", "label rupture, for a window whose probability reaches the threshold; same data");
    c.param("model", vita::ParamType::path,
            "The rupture model file (vita train-rupture; docs/rupture.md, \"Model file\"); \"\": the shipped "
            "model, trained on the SYNTHETIC set (rupture-synthetic.vitaseqn in the plugin's data folder)")
        .def("");
    c.param("threshold", vita::ParamType::number, "A rupture from this probability on; -1: the model's own threshold")
        .def(-1.0)
        .range(-1, 1);
    c.param("late_rule", vita::ParamType::string,
            "Late fusion's rule: original (p_audio < 0.5 ? min : max), mean, min, max; \"\": the model's")
        .def("");
    c.param("clock", vita::ParamType::string,
            "stamps: a vector's time is its message's stamp (one clock for voice and face, live); t_s: its own "
            "`t_s` feature, stream seconds (a replayed or sped-up room; vectors without one are not used)")
        .def("stamps");
    c.param("grace_s", vita::ParamType::number,
            "How long a window waits for a modality that is late once the other has passed its end")
        .def(2.0)
        .range(0, 60);
    return c;
  }

  void configure(const vita::Params& p) override {
    fs::path file = p.get<std::string>("model");
    if (file.empty()) {
      if (p.data_dir().empty())
        throw vita::ConfigError("model", "no model file given, and the host gives no data folder for the shipped one");
      file = p.data_dir() / kShippedModel;
    }
    try {
      model_ = seqnn::load_model(file);
    } catch (const std::exception& e) {
      throw vita::ConfigError("model", e.what());
    }
    const json& meta = model_.metadata;
    auto fail = [&](const std::string& why) { throw vita::ConfigError("model", file.string() + ": " + why); };
    fusion_ = meta.value("fusion", std::string());
    std::map<std::string, std::vector<std::string>> expected;
    if (fusion_ == "late") expected = {{"audio", rupture::audio_names()}, {"face", rupture::face_names()}};
    else if (fusion_ == "audio") expected = {{"audio", rupture::audio_names()}};
    else if (fusion_ == "face") expected = {{"face", rupture::face_names()}};
    else if (fusion_ == "early") {
      auto both = rupture::audio_names();
      both.insert(both.end(), rupture::face_names().begin(), rupture::face_names().end());
      expected = {{"early", both}};
    } else {
      fail("metadata.fusion must be late, early, audio or face, got " + meta.value("fusion", json()).dump());
    }
    try {
      seqnn::check_inputs(file, model_, expected);  // refuses other input names, naming them
    } catch (const std::exception& e) {
      throw vita::ConfigError("model", e.what());
    }
    for (const auto& [name, inputs] : expected) predictors_.emplace(name, seqnn::Predictor(model_.network(name)));
    if (fusion_ == "early") early_mean_ = model_.network("early").mean();

    const json window = meta.value("window", json::object());
    windows_.length_s = window.value("length_s", 10);
    windows_.overlap_s = window.value("overlap_s", 3);
    try {
      windows_.check();
    } catch (const std::exception& e) {
      fail(std::string("metadata.window: ") + e.what());
    }
    const double mine = p.get<double>("threshold");
    threshold_ = mine >= 0 ? mine : meta.value("threshold", 0.5);
    if (!(threshold_ >= 0 && threshold_ <= 1)) fail("metadata.threshold must be in [0, 1]");
    std::string rule = p.get<std::string>("late_rule");
    if (rule.empty()) rule = meta.value("late_rule", std::string("original"));
    try {
      late_ = seqnn::parse_late_fusion(rule);
    } catch (const std::exception& e) {
      throw vita::ConfigError(p.get<std::string>("late_rule").empty() ? "model" : "late_rule", e.what());
    }
    grace_s_ = p.get<double>("grace_s");
    const std::string clock = p.get<std::string>("clock");
    if (clock != "stamps" && clock != "t_s")
      throw vita::ConfigError("clock", "clock must be stamps or t_s, got \"" + clock + "\"");
    stream_clock_ = clock == "t_s";
    synthetic_ = meta.value("synthetic", false);
  }

  void start(vita::Context& ctx) override {
    stream_.emplace(windows_, grace_s_);
    ctx.log().info("rupture model: {} fusion, windows of {} s every {} s, threshold {:.2f}", fusion_, windows_.length_s,
                   windows_.stride_s(), threshold_);
    if (synthetic_)
      ctx.log().warn(
          "the rupture model was trained on SYNTHETIC data: it detects made-up signatures, not real "
          "ruptures (docs/rupture.md); train one on your lab's recordings with vita train-rupture");
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const bool audio = in.port == "audio";
    const auto f = vita::msg::FeatureVector::from_message(in.message);
    Columns& columns = audio ? audio_columns_ : face_columns_;
    if (f.names != columns.names) {
      columns.index(f.names, audio ? rupture::audio_names() : rupture::face_names());
      if (!columns.missing.empty())
        ctx.log().warn("{} features from {} lack '{}'; they are not used until a vector has every feature", in.port,
                       in.message.header.source, columns.missing);
    }
    if (!columns.missing.empty()) return;
    Eigen::RowVectorXd values(static_cast<Eigen::Index>(columns.at.size()));
    for (Eigen::Index j = 0; j < values.size(); ++j) values[j] = f.values[columns.at[static_cast<std::size_t>(j)]];
    double t_s = 0;
    if (stream_clock_) {
      // The stream's own seconds, for a room that plays faster or slower than the wall clock.
      const auto at = std::find(f.names.begin(), f.names.end(), "t_s");
      if (at == f.names.end()) {
        if (!warned_no_t_s_)
          ctx.log().warn("{} features from {} have no t_s, which clock = \"t_s\" needs; they are not used", in.port,
                         in.message.header.source);
        warned_no_t_s_ = true;
        return;
      }
      t_s = std::max(0.0, f.values[at - f.names.begin()]);
    } else {
      // Seconds on the stamps' clock (both modalities share it), from the first vector on.
      if (!origin_ns_) origin_ns_ = in.message.header.steady_ns;
      t_s = std::max(0.0, static_cast<double>(in.message.header.steady_ns - *origin_ns_) / 1e9);
    }
    std::vector<rupture::Window> done;
    try {
      done = audio ? stream_->push_audio(t_s, values) : stream_->push_face(t_s, values);
    } catch (const std::invalid_argument& e) {
      ctx.log().warn("{} vector at {:.3f} s not used: {}", in.port, t_s, e.what());
      return;
    }
    for (const auto& w : done) publish(ctx, w);
  }

 private:
  void publish(vita::Context& ctx, const rupture::Window& w) {
    std::optional<double> p_audio, p_face, p;
    std::string inputs = w.has_audio && w.has_face ? "both" : w.has_audio ? "audio" : w.has_face ? "face" : "none";
    if (fusion_ == "early") {
      if (w.has_audio || w.has_face) {
        // A missing modality is the training data's mean, which is what z-normalisation makes
        // of the zeros a window without it holds.
        p = predictors_.at("early").predict(
            seqnn::early_fusion_input(w.audio, w.has_audio, w.face, w.has_face, early_mean_));
      }
    } else {
      if (w.has_audio && predictors_.count("audio")) p_audio = predictors_.at("audio").predict(w.audio);
      if (w.has_face && predictors_.count("face")) p_face = predictors_.at("face").predict(w.face);
      p = fusion_ == "late" ? seqnn::fuse_late(p_audio, p_face, late_) : fusion_ == "audio" ? p_audio : p_face;
      inputs = p_audio && p_face ? "both" : p_audio ? "audio" : p_face ? "face" : "none";
    }
    json data = {{"start_s", w.start_s},
                 {"end_s", w.start_s + windows_.length_s},
                 {"inputs", inputs},
                 {"p_audio", p_audio ? json(*p_audio) : json()},
                 {"p_face", p_face ? json(*p_face) : json()},
                 {"threshold", threshold_}};
    vita::msg::Event e;
    e.label = "rupture_probability";
    e.probability = p.value_or(0.0);
    e.data = data;
    ctx.publish("probability", e.to_message());
    if (p && *p >= threshold_) {
      e.label = "rupture";
      ctx.publish("rupture", e.to_message());
    }
  }

  seqnn::Model model_;
  std::map<std::string, seqnn::Predictor> predictors_;
  Eigen::RowVectorXd early_mean_;
  std::string fusion_;
  seqnn::LateFusion late_;
  rupture::WindowOptions windows_;
  double threshold_ = 0.5, grace_s_ = 2.0;
  bool synthetic_ = false;
  bool stream_clock_ = false, warned_no_t_s_ = false;
  std::optional<rupture::LiveWindows> stream_;
  std::optional<std::int64_t> origin_ns_;
  Columns audio_columns_, face_columns_;
};

}  // namespace

VITA_PLUGIN(RuptureDetector)
