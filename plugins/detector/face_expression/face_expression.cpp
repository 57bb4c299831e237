// detector.face_expression: the seven facial expression probabilities of face-api's
// expression network for each face box (or each whole frame), and valence and arousal from
// them on Russell's circumplex, smoothed over time. README.md documents ports, parameters,
// the box message and the circumplex table.
#include "vita_face/circumplex.hpp"
#include "vita_face/expression_net.hpp"

#include <vita/vita.hpp>

#include <dlfcn.h>

#include <algorithm>
#include <cmath>
#include <deque>
#include <filesystem>
#include <optional>
#include <string>

namespace {

namespace fs = std::filesystem;

fs::path own_directory() {
  static const int anchor = 0;
  Dl_info info{};
  if (dladdr(&anchor, &info) && info.dli_fname) return fs::absolute(info.dli_fname).parent_path();
  return {};
}

// A face box in frame pixels, as the box message carries it.
struct FaceBox {
  double x = 0, y = 0, width = 0, height = 0;
  double confidence = 1.0;
  std::optional<std::uint64_t> frame_seq;  // which frame it was found in; none: the latest
};

FaceBox parse_box(const vita::msg::Event& e) {
  FaceBox b;
  auto number = [&](const char* key) {
    if (!e.data.contains(key) || !e.data[key].is_number())
      throw std::runtime_error("face box event: data." + std::string(key) + " must be a number, got " +
                               (e.data.contains(key) ? e.data[key].dump() : std::string("nothing")) +
                               " (data: " + e.data.dump() + ")");
    return e.data[key].get<double>();
  };
  b.x = number("x");
  b.y = number("y");
  b.width = number("width");
  b.height = number("height");
  b.confidence = e.probability;
  if (e.data.contains("frame_seq") && !e.data["frame_seq"].is_null()) {
    if (!e.data["frame_seq"].is_number_unsigned())
      throw std::runtime_error("face box event: data.frame_seq must be an unsigned integer, got " +
                               e.data["frame_seq"].dump());
    b.frame_seq = e.data["frame_seq"].get<std::uint64_t>();
  }
  return b;
}

// The RGB pixels of `frame` inside the box, cut as face-api cuts a detection: the box floored
// to whole pixels and clipped to the frame. Empty when nothing of the box is inside.
vita_face::RgbImage crop_rgb(const vita::msg::VideoFrame& frame, const FaceBox& box) {
  const int x0 = std::clamp(static_cast<int>(std::floor(box.x)), 0, frame.width);
  const int y0 = std::clamp(static_cast<int>(std::floor(box.y)), 0, frame.height);
  const int x1 = std::clamp(static_cast<int>(std::floor(box.x + box.width)), 0, frame.width);
  const int y1 = std::clamp(static_cast<int>(std::floor(box.y + box.height)), 0, frame.height);
  vita_face::RgbImage crop;
  if (x1 <= x0 || y1 <= y0) return crop;
  crop.width = x1 - x0;
  crop.height = y1 - y0;
  crop.pixels.resize(static_cast<std::size_t>(crop.width) * crop.height * 3);
  const int bpp = vita::msg::bytes_per_pixel(frame.format);
  // Channel offsets of R, G, B within a pixel; gray repeats its one channel.
  int r = 0, g = 1, b = 2;
  switch (frame.format) {
    case vita::msg::PixelFormat::gray8: r = g = b = 0; break;
    case vita::msg::PixelFormat::bgr8:
    case vita::msg::PixelFormat::bgra8: r = 2, b = 0; break;
    default: break;
  }
  const auto* pixels = reinterpret_cast<const unsigned char*>(frame.pixels.data());
  float* out = crop.pixels.data();
  for (int y = y0; y < y1; ++y) {
    const unsigned char* row = pixels + static_cast<std::size_t>(y) * frame.stride;
    for (int x = x0; x < x1; ++x) {
      const unsigned char* p = row + static_cast<std::size_t>(x) * bpp;
      *out++ = p[r];
      *out++ = p[g];
      *out++ = p[b];
    }
  }
  return crop;
}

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
            "Folder with face_expression_model-weights_manifest.json and its .bin; empty: the copy installed beside the plugin")
        .def("");
    c.param("smoothing_s", vita::ParamType::number,
            "Time constant of the exponential smoothing of valence and arousal, seconds (0: none)")
        .def(1.0)
        .range(0.0, 3600.0);
    c.param("frame_buffer", vita::ParamType::integer,
            "Recent frames kept for boxes that arrive after their frame (boxes mode)")
        .def(8)
        .range(1, 256);
    c.param("min_face_pixels", vita::ParamType::integer, "Boxes narrower or lower than this (after clipping) are skipped")
        .def(8)
        .range(1, 4096);
    return c;
  }

  void configure(const vita::Params& p) override {
    whole_frame_ = p.get<std::string>("face_source") == "whole_frame";
    fs::path dir = p.get<std::string>("model_dir");
    if (dir.empty()) {
      const fs::path beside = own_directory() / "detector.face_expression";
      const fs::path fallback = VITA_FACE_EXPRESSION_MODEL_FALLBACK;
      const char* manifest = "face_expression_model-weights_manifest.json";
      std::error_code ec;
      dir = fs::is_regular_file(beside / manifest, ec) ? beside : fallback;
      if (!fs::is_regular_file(dir / manifest, ec))
        throw vita::ConfigError("model_dir", "the face-api expression model is missing (looked in " + beside.string() +
                                                 " and " + fallback.string() +
                                                 "); run `npm ci` in plugins/detector/face_expression and rebuild, "
                                                 "or set model_dir");
    }
    try {
      net_ = vita_face::ExpressionNet::load(dir);
    } catch (const vita_face::ModelError& e) {
      throw vita::ConfigError("model_dir", e.what());
    }
    model_dir_ = dir;
    smoother_ = vita_face::AffectSmoother(p.get<double>("smoothing_s"));
    frame_buffer_ = p.get<std::size_t>("frame_buffer");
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
      frames_.push_back(std::move(frame));
      if (frames_.size() > frame_buffer_) frames_.pop_front();
      // Boxes that came before their frame.
      std::deque<FaceBox> waiting;
      waiting.swap(pending_);
      for (auto& box : waiting) place(ctx, box);
      return;
    }
    const auto event = vita::msg::Event::from_message(in.message);
    if (whole_frame_) {
      if (!warned_boxes_ignored_)
        ctx.log().warn("face_source is whole_frame: boxes on the faces input are ignored");
      warned_boxes_ignored_ = true;
      return;
    }
    if (event.label != "face") return;  // a detector may publish other events on the same port
    place(ctx, parse_box(event));
  }

  void stop(vita::Context& ctx) override {
    if (!pending_.empty() || unmatched_ > 0)
      ctx.log().warn("{} face box(es) never matched a buffered frame ({} still waiting at stop)",
                     unmatched_ + pending_.size(), pending_.size());
    ctx.log().info("{} face(s) analysed", analysed_);
  }

 private:
  // Runs the box on its frame, keeps it until the frame arrives, or drops it when its frame
  // has left the buffer.
  void place(vita::Context& ctx, const FaceBox& box) {
    if (frames_.empty()) {
      if (box.frame_seq) hold(box);
      return;
    }
    if (!box.frame_seq) {
      analyse(ctx, frames_.back(), box);
      return;
    }
    for (const auto& frame : frames_) {
      if (frame.header.seq == *box.frame_seq) {
        analyse(ctx, frame, box);
        return;
      }
    }
    if (*box.frame_seq > frames_.back().header.seq) {
      hold(box);
    } else {
      ++unmatched_;
    }
  }

  void hold(const FaceBox& box) {
    pending_.push_back(box);
    if (pending_.size() > frame_buffer_) {
      pending_.pop_front();
      ++unmatched_;
    }
  }

  void analyse(vita::Context& ctx, const vita::msg::VideoFrame& frame, const FaceBox& box) {
    const auto crop = crop_rgb(frame, box);
    if (crop.width < min_face_pixels_ || crop.height < min_face_pixels_) return;
    const auto p = net_.predict(crop);
    const auto affect = vita_face::to_affect(p);
    ++analysed_;

    vita::msg::FeatureVector expressions;
    for (auto label : vita_face::kExpressionLabels) expressions.names.emplace_back(label);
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
  vita_face::ExpressionNet net_;
  vita_face::AffectSmoother smoother_{1.0};
  std::size_t frame_buffer_ = 8;
  int min_face_pixels_ = 8;
  std::deque<vita::msg::VideoFrame> frames_;
  std::deque<FaceBox> pending_;
  std::size_t unmatched_ = 0, analysed_ = 0;
  bool warned_boxes_ignored_ = false;
};

}  // namespace

VITA_PLUGIN(FaceExpression)
