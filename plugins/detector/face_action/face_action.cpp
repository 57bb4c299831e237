// detector.face_action: OpenFace's 35 facial action features per frame (AU01_r .. AU45_r,
// AU01_c .. AU45_c), and their means per second for the rupture detector. Three sources, one
// message: 68 landmarks estimated geometrically against the coachee's neutral face, an
// OpenFace FeatureExtraction CSV file, or the FeatureExtraction binary run on a video.
// README.md documents the parameters, the sources and every AU's formula.
#include "vita_face_action/action_units.hpp"
#include "vita_face_action/openface_csv.hpp"

#include <vita/vita.hpp>

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <optional>

namespace {

namespace fs = std::filesystem;
using vita::face_action::ActionFeatures;

vita::msg::FeatureVector to_features(const ActionFeatures& f) {
  vita::msg::FeatureVector v;
  v.names = vita::face_action::feature_names();
  v.values.resize(static_cast<Eigen::Index>(f.size()));
  for (std::size_t i = 0; i < f.size(); ++i) v.values[static_cast<Eigen::Index>(i)] = f[i];
  return v;
}

// Where the landmark names sit in a feature vector, found once per distinct name list.
struct LandmarkLayout {
  std::vector<std::string> names;
  std::array<Eigen::Index, vita::face_action::kLandmarkCount> x{}, y{};
  std::optional<Eigen::Index> pitch, yaw, roll, success, timestamp;

  static LandmarkLayout of(const std::vector<std::string>& names) {
    LandmarkLayout l;
    l.names = names;
    std::map<std::string_view, Eigen::Index> at;
    for (std::size_t i = 0; i < names.size(); ++i) at.emplace(names[i], static_cast<Eigen::Index>(i));
    auto index = [&](const std::string& name) {
      auto it = at.find(name);
      if (it == at.end())
        throw std::runtime_error("landmarks: the feature vector has no '" + name +
                                 "' (expected x_0..x_67 and y_0..y_67 in pixels, OpenFace's names; got " +
                                 std::to_string(names.size()) + " features" +
                                 (names.empty() ? std::string() : ", the first '" + names.front() + "'") + ")");
      return it->second;
    };
    for (std::size_t i = 0; i < vita::face_action::kLandmarkCount; ++i) {
      l.x[i] = index("x_" + std::to_string(i));
      l.y[i] = index("y_" + std::to_string(i));
    }
    auto optional = [&](const char* name) -> std::optional<Eigen::Index> {
      auto it = at.find(name);
      if (it == at.end()) return std::nullopt;
      return it->second;
    };
    l.pitch = optional("pose_Rx");
    l.yaw = optional("pose_Ry");
    l.roll = optional("pose_Rz");
    l.success = optional("success");
    l.timestamp = optional("timestamp");
    return l;
  }
};

class FaceAction final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.face_action", vita::Kind::detector,
                     "OpenFace's 35 action-unit features per frame and per second: from 68 landmarks "
                     "(geometric, against the coachee's neutral face), an OpenFace CSV or FeatureExtraction");
    c.version = "0.1.0";
    c.optional_input("landmarks", "features",
                     "source = landmarks: per face and frame x_0..x_67, y_0..y_67 (pixels), optional "
                     "pose_Rx, pose_Ry, pose_Rz (radians), success, timestamp (s)");
    c.output("actions", "features", "Per frame: AU01_r..AU45_r (0-5), then AU01_c..AU45_c (0/1), OpenFace's order");
    c.output("per_second", "features",
             "The same 35 names, means over each second (presences: the fraction of frames present)");
    c.param("source", vita::ParamType::string,
            "landmarks: estimate from the landmarks input; openface_csv: play an OpenFace CSV file; "
            "openface_binary: run FeatureExtraction on `video` and play its CSV")
        .def("landmarks")
        .one_of({"landmarks", "openface_csv", "openface_binary"});
    c.param("baseline_s", vita::ParamType::number,
            "Length of the neutral span at the start of the stream, seconds (geometric estimates)")
        .def(10.0)
        .range(0.1, 3600.0);
    c.param("noise_margin", vita::ParamType::number,
            "Movements within this many neutral spreads (1.4826 MAD) of neutral count as 0")
        .def(2.0)
        .range(0.0, 20.0);
    c.param("presence_threshold", vita::ParamType::number, "AUxx_c is 1 from this AUxx_r on (geometric estimates)")
        .def(1.0)
        .range(0.01, 5.0);
    c.param("full_scale", vita::ParamType::table,
            "Per AU (e.g. { AU12 = 0.1 }): the movement from neutral that is intensity 5; README.md has the defaults")
        .def(nlohmann::json::object());
    c.param("csv", vita::ParamType::path, "source = openface_csv: the FeatureExtraction CSV file").def("");
    c.param("video", vita::ParamType::path, "source = openface_binary: the video file FeatureExtraction reads").def("");
    c.param("executable", vita::ParamType::string,
            "source = openface_binary: the program, looked up on PATH unless it has a slash")
        .def("FeatureExtraction");
    c.param("openface_args", vita::ParamType::string_list,
            "source = openface_binary: more arguments after -f VIDEO -out_dir DIR -2Dfp -pose -aus")
        .def(nlohmann::json::array());
    c.param("out_dir", vita::ParamType::path,
            "source = openface_binary: where FeatureExtraction writes (empty: a new folder in the temp dir)")
        .def("");
    c.param("au_source", vita::ParamType::string,
            "CSV sources: openface = the file's AU columns; landmarks = estimate from its x_i, y_i columns")
        .def("openface")
        .one_of({"openface", "landmarks"});
    c.param("face_id", vita::ParamType::integer, "CSV sources: the face_id whose rows are played").def(0).at_least(0);
    c.param("playback_speed", vita::ParamType::number,
            "CSV sources: 1 plays rows at their timestamps, 2 twice as fast, 0 all at once")
        .def(1.0)
        .range(0.0, 1000.0);
    c.param("stop_at_end", vita::ParamType::boolean, "CSV sources: stop the pipeline after the last row").def(false);
    return c;
  }

  void configure(const vita::Params& p) override {
    source_ = p.get<std::string>("source");
    vita::face_action::EstimatorOptions options;
    options.baseline_s = p.get<double>("baseline_s");
    options.noise_margin = p.get<double>("noise_margin");
    options.presence_threshold = p.get<double>("presence_threshold");
    for (const auto& [au, v] : p.raw().at("full_scale").items()) {
      if (!v.is_number())
        throw vita::ConfigError("full_scale", "full_scale." + au + ": expected a number, got " + v.dump());
      options.full_scale[au] = v.get<double>();
    }
    try {
      estimator_.emplace(options);
    } catch (const std::invalid_argument& e) {
      throw vita::ConfigError("full_scale", e.what());
    }
    from_landmarks_ = source_ == "landmarks" || p.get<std::string>("au_source") == "landmarks";
    speed_ = p.get<double>("playback_speed");
    stop_at_end_ = p.get<bool>("stop_at_end");
    if (source_ == "landmarks") return;

    fs::path csv = p.get<std::string>("csv");
    if (source_ == "openface_binary") {
      const auto exe_name = p.get<std::string>("executable");
      const fs::path exe = vita::face_action::find_executable(exe_name);
      if (exe.empty())
        throw vita::ConfigError("executable", "OpenFace's " + exe_name +
                                                  " is not on PATH (PATH=" + (getenv("PATH") ? getenv("PATH") : "") +
                                                  "); install OpenFace 2.2 and put its bin folder on PATH, or use "
                                                  "source = \"landmarks\" or \"openface_csv\"");
      const fs::path video = p.get<std::string>("video");
      std::error_code ec;
      if (video.empty()) throw vita::ConfigError("video", "source = openface_binary needs the video file to analyse");
      if (!fs::is_regular_file(video, ec)) throw vita::ConfigError("video", video.string() + ": no such file");
      fs::path out = p.get<std::string>("out_dir");
      if (out.empty()) out = fs::temp_directory_path() / ("vita-openface-" + std::to_string(::getpid()));
      try {
        csv = vita::face_action::run_feature_extraction(exe, video, out,
                                                        p.get<std::vector<std::string>>("openface_args"));
      } catch (const std::exception& e) {
        throw vita::ConfigError("executable", e.what());
      }
    } else if (csv.empty()) {
      throw vita::ConfigError("csv", "source = openface_csv needs the CSV file");
    }
    try {
      csv_ = vita::face_action::read_openface_csv(csv, p.get<long long>("face_id"));
    } catch (const vita::face_action::CsvError& e) {
      throw vita::ConfigError(source_ == "openface_csv" ? "csv" : "executable", e.what());
    }
    if (from_landmarks_ && !csv_.has_landmarks)
      throw vita::ConfigError("au_source", csv.string() +
                                               ": au_source = landmarks needs the columns x_0..x_67, "
                                               "y_0..y_67 (FeatureExtraction -2Dfp)");
    if (!from_landmarks_ && !csv_.has_aus)
      throw vita::ConfigError("au_source", csv.string() +
                                               ": no AU columns (FeatureExtraction -aus); set au_source = "
                                               "\"landmarks\" to estimate them from the landmarks");
  }

  void start(vita::Context& ctx) override {
    if (source_ == "landmarks") {
      ctx.log().info("action units from landmarks; neutral face over the first {} s", estimator_->baseline().span_s());
      return;
    }
    ctx.log().info("action units from {} ({} rows of face {}, {})", csv_.file.string(), csv_.rows.size(),
                   csv_.rows.empty() ? 0 : csv_.rows.front().face_id,
                   from_landmarks_ ? "estimated from its landmarks" : "OpenFace's own");
    start_ns_ = vita::steady_now_ns();
    ctx.add_timer(std::chrono::milliseconds(10));
  }

  void on_timer(vita::Context& ctx, int) override {
    if (next_row_ >= csv_.rows.size()) return;
    const double first = csv_.rows.front().timestamp;
    const double elapsed = static_cast<double>(vita::steady_now_ns() - start_ns_) / 1e9 * speed_;
    while (next_row_ < csv_.rows.size() && (speed_ == 0 || csv_.rows[next_row_].timestamp - first <= elapsed)) {
      const auto& row = csv_.rows[next_row_++];
      ActionFeatures f{};
      if (row.success) {
        if (from_landmarks_) f = estimator_->estimate(*row.landmarks, row.pose, row.timestamp);
        else f = *row.aus;
      }
      emit(ctx, f, row.timestamp);
    }
    if (next_row_ >= csv_.rows.size()) {
      flush(ctx);
      if (stop_at_end_) ctx.request_stop("end of " + csv_.file.filename().string());
    }
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (source_ != "landmarks") {
      if (!warned_input_) ctx.log().warn("source = {}: the landmarks input is ignored", source_);
      warned_input_ = true;
      return;
    }
    const auto v = vita::msg::FeatureVector::from_message(in.message);
    if (!layout_ || layout_->names != v.names) layout_ = LandmarkLayout::of(v.names);
    const auto& l = *layout_;
    const double t = l.timestamp ? v.values[*l.timestamp] : static_cast<double>(in.message.header.steady_ns) / 1e9;
    ActionFeatures f{};
    // A frame the landmark fit failed on is all zeros, as OpenFace writes it.
    if (!l.success || v.values[*l.success] >= 0.5) {
      vita::face_action::Landmarks points;
      for (std::size_t i = 0; i < points.size(); ++i) points[i] = {v.values[l.x[i]], v.values[l.y[i]]};
      vita::face_action::HeadPose pose;
      if (l.pitch && l.yaw && l.roll) pose = {v.values[*l.pitch], v.values[*l.yaw], v.values[*l.roll], true};
      try {
        f = estimator_->estimate(points, pose, t);
      } catch (const std::invalid_argument& e) {
        ++degenerate_;  // a fit that collapsed: treat like a failed frame
      }
    }
    emit(ctx, f, t);
  }

  void stop(vita::Context& ctx) override {
    flush(ctx);
    if (degenerate_ > 0) ctx.log().warn("{} frame(s) with collapsed landmarks published as zeros", degenerate_);
    ctx.log().info("{} frame(s), {} second(s) summarised{}", frames_, seconds_,
                   from_landmarks_ ? (estimator_->baseline().ready()
                                          ? "; neutral face learnt from " +
                                                std::to_string(estimator_->baseline().samples()) + " frame(s)"
                                          : std::string("; the neutral span never ended"))
                                   : std::string());
  }

 private:
  void emit(vita::Context& ctx, const ActionFeatures& f, double t) {
    ++frames_;
    ctx.publish("actions", to_features(f).to_message());
    for (const auto& s : summary_.add(t, f)) publish_second(ctx, s);
  }

  void flush(vita::Context& ctx) {
    for (const auto& s : summary_.flush()) publish_second(ctx, s);
  }

  void publish_second(vita::Context& ctx, const vita::face_action::PerSecondSummary::Second& s) {
    ++seconds_;
    ctx.publish("per_second", to_features(s.mean).to_message());
  }

  std::string source_;
  std::optional<vita::face_action::ActionUnitEstimator> estimator_;
  vita::face_action::PerSecondSummary summary_;
  bool from_landmarks_ = true, stop_at_end_ = false, warned_input_ = false;
  double speed_ = 1.0;
  vita::face_action::OpenFaceCsv csv_;
  std::size_t next_row_ = 0, frames_ = 0, seconds_ = 0, degenerate_ = 0;
  std::int64_t start_ns_ = 0;
  std::optional<LandmarkLayout> layout_;
};

}  // namespace

VITA_PLUGIN(FaceAction)
