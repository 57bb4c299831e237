#include "vita_vision/face_box.hpp"

#include <opencv2/imgproc.hpp>

#include <stdexcept>

namespace vita_vision {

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
  return b;
}

vita::msg::Event face_box_event(const FaceBox& box, const nlohmann::json& extra) {
  vita::msg::Event e;
  e.label = "face";
  e.probability = box.confidence;
  e.data = {{"x", box.x}, {"y", box.y}, {"width", box.width}, {"height", box.height}, {"coachee", box.coachee}};
  e.data["frame_seq"] = box.frame_seq ? nlohmann::json(*box.frame_seq) : nlohmann::json();
  if (box.track_id) e.data["track_id"] = *box.track_id;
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

}  // namespace vita_vision
