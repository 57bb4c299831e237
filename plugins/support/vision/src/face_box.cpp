#include "vita_vision/face_box.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace vita::vision {

FaceBox parse_face_box(const vita::msg::Event& e) {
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
  if (e.data.contains("track_id") && e.data["track_id"].is_number_integer())
    b.track_id = e.data["track_id"].get<std::int64_t>();
  if (e.data.contains("coachee") && e.data["coachee"].is_boolean()) b.coachee = e.data["coachee"].get<bool>();
  if (e.data.contains("detector") && !e.data["detector"].is_null()) {
    if (!e.data["detector"].is_string())
      throw std::runtime_error("face box event: data.detector must be a string (the detector's backend), got " +
                               e.data["detector"].dump());
    b.detector = e.data["detector"].get<std::string>();
  }
  return b;
}

vita::msg::Event face_box_event(const FaceBox& box, const nlohmann::json& extra) {
  vita::msg::Event e;
  e.label = "face";
  e.probability = box.confidence;
  e.data = {{"x", box.x}, {"y", box.y}, {"width", box.width}, {"height", box.height}, {"coachee", box.coachee}};
  e.data["frame_seq"] = box.frame_seq ? nlohmann::json(*box.frame_seq) : nlohmann::json();
  if (box.track_id) e.data["track_id"] = *box.track_id;
  if (!box.detector.empty()) e.data["detector"] = box.detector;
  for (const auto& [key, value] : extra.items()) e.data[key] = value;
  return e;
}

cv::Mat frame_gray(const vita::msg::VideoFrame& frame) {
  const cv::Mat view = frame_mat(frame);
  cv::Mat gray;
  switch (frame.format) {
    case vita::msg::PixelFormat::gray8: return view;
    case vita::msg::PixelFormat::rgb8: cv::cvtColor(view, gray, cv::COLOR_RGB2GRAY); break;
    case vita::msg::PixelFormat::bgr8: cv::cvtColor(view, gray, cv::COLOR_BGR2GRAY); break;
    case vita::msg::PixelFormat::rgba8: cv::cvtColor(view, gray, cv::COLOR_RGBA2GRAY); break;
    case vita::msg::PixelFormat::bgra8: cv::cvtColor(view, gray, cv::COLOR_BGRA2GRAY); break;
  }
  return gray;
}

void FrameMatcher::add_frame(vita::msg::VideoFrame frame, const Handler& handle) {
  frames_.push_back(std::move(frame));
  if (frames_.size() > capacity_) frames_.pop_front();
  std::deque<FaceBox> waiting;
  waiting.swap(pending_);
  for (const auto& box : waiting) add_box(box, handle);
}

void FrameMatcher::add_box(const FaceBox& box, const Handler& handle) {
  if (frames_.empty()) {
    if (box.frame_seq) hold(box);
    return;
  }
  if (!box.frame_seq) {
    handle(frames_.back(), box);
    return;
  }
  for (const auto& frame : frames_) {
    if (frame.header.seq == *box.frame_seq) {
      handle(frame, box);
      return;
    }
  }
  if (*box.frame_seq > frames_.back().header.seq) {
    hold(box);
  } else {
    ++dropped_;
  }
}

void FrameMatcher::hold(const FaceBox& box) {
  pending_.push_back(box);
  if (pending_.size() > capacity_) {
    pending_.pop_front();
    ++dropped_;
  }
}

vita::face_net::RgbImage crop_rgb(const vita::msg::VideoFrame& frame, const FaceBox& box) {
  const int x0 = std::clamp(static_cast<int>(std::floor(box.x)), 0, frame.width);
  const int y0 = std::clamp(static_cast<int>(std::floor(box.y)), 0, frame.height);
  const int x1 = std::clamp(static_cast<int>(std::floor(box.x + box.width)), 0, frame.width);
  const int y1 = std::clamp(static_cast<int>(std::floor(box.y + box.height)), 0, frame.height);
  vita::face_net::RgbImage crop;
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

}  // namespace vita::vision
