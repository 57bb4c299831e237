// A face box as the bus carries it (docs/messages.md, `event` with label "face"), and the
// small frame buffer that consumers of boxes use to cut each box from the frame it was found in.
#pragma once

#include "vita_vision/mat_frame.hpp"

#include "vita_face_net/expression_net.hpp"

#include <vita/messages.hpp>

#include <opencv2/core.hpp>

#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <string>

namespace vita::vision {

struct FaceBox {
  double x = 0, y = 0, width = 0, height = 0;  // frame pixels, may be fractional
  double confidence = 1.0;                     // the event's probability
  std::optional<std::uint64_t> frame_seq;      // the frame it was found in; none: the latest
  std::optional<std::int64_t> track_id;        // detector.face's track, when it tracks
  bool coachee = false;                        // detector.face's choice of the coachee
  std::string detector;                        // detector.face's backend ("hog", "tiny_face", ...); empty: not said

  cv::Rect2d rect() const { return {x, y, width, height}; }
};

// Reads data {x, y, width, height, frame_seq?, track_id?, coachee?, detector?}; throws
// std::runtime_error naming the key and the value when one is missing or of the wrong type.
FaceBox parse_face_box(const vita::msg::Event& event);
// The event detector.face publishes: label "face", probability = confidence; `extra` entries are
// added to data (e.g. the detector's raw score).
vita::msg::Event face_box_event(const FaceBox& box, const nlohmann::json& extra = nlohmann::json::object());

// The frame as 8-bit gray (a view when it is gray8 already, else a converted copy).
cv::Mat frame_gray(const vita::msg::VideoFrame& frame);

// The RGB pixels of `frame` inside the box, cut as face-api cuts a detection: the box floored
// to whole pixels and clipped to the frame. Empty when nothing of the box is inside.
vita::face_net::RgbImage crop_rgb(const vita::msg::VideoFrame& frame, const FaceBox& box);

// Matches boxes to the frames they were found in: keeps the last `capacity` frames, lets boxes
// that arrive before their frame wait (at most `capacity` of them), and counts the boxes whose
// frame has already left the buffer. A box without frame_seq goes with the newest frame.
class FrameMatcher {
 public:
  using Handler = std::function<void(const vita::msg::VideoFrame&, const FaceBox&)>;
  explicit FrameMatcher(std::size_t capacity = 8) : capacity_(capacity) {}

  void set_capacity(std::size_t capacity) { capacity_ = capacity; }
  // Adds a frame and runs the waiting boxes that belong to it.
  void add_frame(vita::msg::VideoFrame frame, const Handler& handle);
  // Runs `handle` on the box's frame now, keeps the box until its frame comes, or drops it.
  void add_box(const FaceBox& box, const Handler& handle);

  std::size_t waiting() const { return pending_.size(); }
  std::size_t dropped() const { return dropped_; }

 private:
  void hold(const FaceBox& box);

  std::size_t capacity_;
  std::deque<vita::msg::VideoFrame> frames_;
  std::deque<FaceBox> pending_;
  std::size_t dropped_ = 0;
};

}  // namespace vita::vision
