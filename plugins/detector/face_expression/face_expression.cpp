// detector.face_expression: the seven facial expression probabilities of face-api's
// expression network for each face box (or each whole frame), and valence and arousal from
// them on Russell's circumplex, smoothed over time. README.md documents ports, parameters,
// the box message and the circumplex table.
#include "vita_face_net/circumplex.hpp"
#include "vita_face_net/expression_net.hpp"
#include "vita_vision/face_chain.hpp"

#include <vita/vita.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

namespace {

namespace fs = std::filesystem;

using vita::vision::FaceBox;

using vita::vision::crop_rgb;

class FaceExpression final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.face_expression", vita::Kind::detector,
                     "Facial expression probabilities (face-api's expression net in C++), valence and arousal");
    c.version = "0.1.0";
    c.input("frames", "video", "Camera or image-sequence frames (gray8, rgb8, bgr8, rgba8, bgra8)");
    c.optional_input("faces", "event",
                     "Face boxes: label \"face\", probability = confidence, data {x, y, width, height, frame_seq}");
    c.output("expressions", "features",
             "Per face: neutral, happy, sad, angry, fearful, disgusted, surprised, valence, arousal (this frame)");
    c.output("affect", "features", "Per face: valence, arousal, smoothed over time");
    c.param("face_source", vita::ParamType::string,
            "\"boxes\": faces from the faces input; \"whole_frame\": every frame is one face (pre-cropped images)")
        .def("boxes")
        .one_of({"boxes", "whole_frame"});
    c.param("model_dir", vita::ParamType::path,
            "Folder with face_expression_model-weights_manifest.json and its .bin; empty: the plugin's data folder "
            "(share/vita/detector.face_expression)")
        .def("");
    c.param("smoothing_s", vita::ParamType::number,
            "Time constant of the exponential smoothing of valence and arousal, seconds (0: none)")
        .def(1.0)
        .range(0.0, 3600.0);
    c.param("frame_buffer", vita::ParamType::integer,
            "Recent frames kept for boxes that arrive after their frame (boxes mode; the delay of detection and "
            "landmarks, and more)")
        .def(32)
        .range(1, 256);
    c.param("min_face_pixels", vita::ParamType::integer,
            "Boxes narrower or lower than this (after clipping) are skipped")
        .def(8)
        .range(1, 4096);
    return c;
  }

  void configure(const vita::Params& p) override {
    whole_frame_ = p.get<std::string>("face_source") == "whole_frame";
    fs::path dir;
    try {
      dir = vita::vision::find_expression_model(p.get<std::string>("model_dir"), {p.data_dir()});
    } catch (const vita::face_net::ModelError& e) {
      throw vita::ConfigError("model_dir", std::string(e.what()) + "; or set model_dir to a folder that holds it");
    }
    try {
      net_ = vita::face_net::ExpressionNet::load(dir);
    } catch (const vita::face_net::ModelError& e) {
      throw vita::ConfigError("model_dir", e.what());
    }
    model_dir_ = dir;
    smoother_ = vita::face_net::AffectSmoother(p.get<double>("smoothing_s"));
    matcher_.set_capacity(p.get<std::size_t>("frame_buffer"));
    min_face_pixels_ = p.get<int>("min_face_pixels");
  }

  void start(vita::Context& ctx) override {
    ctx.log().info("expression model from {}; faces from {}", model_dir_.string(),
                   whole_frame_ ? "whole frames" : "the faces input");
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "frames") {
      auto frame = vita::msg::VideoFrame::from_message(in.message);  // checks the size against the stride
      if (whole_frame_) {
        FaceBox box;
        box.width = frame.width;
        box.height = frame.height;
        analyse(ctx, frame, box);
        return;
      }
      matcher_.add_frame(std::move(frame), analyser(ctx));
      return;
    }
    const auto event = vita::msg::Event::from_message(in.message);
    if (whole_frame_) {
      if (!warned_boxes_ignored_) ctx.log().warn("face_source is whole_frame: boxes on the faces input are ignored");
      warned_boxes_ignored_ = true;
      return;
    }
    if (event.label != "face") return;  // a detector may publish other events on the same port
    matcher_.add_box(vita::vision::parse_face_box(event), analyser(ctx));
  }

  void stop(vita::Context& ctx) override {
    if (matcher_.dropped() > 0 || matcher_.waiting() > 0)
      ctx.log().warn("{} face box(es) never matched a buffered frame ({} still waiting at stop)",
                     matcher_.dropped() + matcher_.waiting(), matcher_.waiting());
    ctx.log().info("{} face(s) analysed", analysed_);
  }

 private:
  vita::vision::FrameMatcher::Handler analyser(vita::Context& ctx) {
    return [this, &ctx](const vita::msg::VideoFrame& frame, const FaceBox& box) { analyse(ctx, frame, box); };
  }

  void analyse(vita::Context& ctx, const vita::msg::VideoFrame& frame, const FaceBox& box) {
    const auto crop = crop_rgb(frame, box);
    if (crop.width < min_face_pixels_ || crop.height < min_face_pixels_) return;
    const auto p = net_.predict(crop);
    const auto affect = vita::face_net::to_affect(p);
    ++analysed_;

    vita::msg::FeatureVector expressions;
    for (auto label : vita::face_net::kExpressionLabels) expressions.names.emplace_back(label);
    expressions.names.insert(expressions.names.end(), {"valence", "arousal"});
    expressions.values.resize(static_cast<Eigen::Index>(expressions.names.size()));
    for (std::size_t k = 0; k < p.size(); ++k) expressions.values[static_cast<Eigen::Index>(k)] = p[k];
    expressions.values[7] = affect.valence;
    expressions.values[8] = affect.arousal;
    ctx.publish("expressions", expressions.to_message());

    // The frame's publication time drives the smoothing, so a replay at another rate smooths
    // over the same number of frames per second of its own clock.
    const auto smoothed = smoother_.update(affect, frame.header.steady_ns);
    vita::msg::FeatureVector out;
    out.names = {"valence", "arousal"};
    out.values.resize(2);
    out.values << smoothed.valence, smoothed.arousal;
    ctx.publish("affect", out.to_message());
  }

  bool whole_frame_ = false;
  fs::path model_dir_;
  vita::face_net::ExpressionNet net_;
  vita::face_net::AffectSmoother smoother_{1.0};
  int min_face_pixels_ = 8;
  vita::vision::FrameMatcher matcher_;
  std::size_t analysed_ = 0;
  bool warned_boxes_ignored_ = false;
};

}  // namespace

VITA_PLUGIN(FaceExpression)
