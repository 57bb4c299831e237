// cv::Mat <-> the `video` message without copying pixels, header-only so that the sensors
// (sensor.camera, sensor.image_sequence) use it without linking the face libraries.
#pragma once

#include <vita/messages.hpp>

#include <opencv2/core.hpp>

#include <memory>

namespace vita::vision {

// A video frame whose pixels are `image` itself (8-bit, 1, 3 or 4 channels as `format` says):
// the Blob shares ownership of the Mat, so the frame keeps it alive and crosses the inproc bus
// without a copy. A Mat that is not continuous is cloned first.
inline vita::msg::VideoFrame frame_of(std::shared_ptr<cv::Mat> image, vita::msg::PixelFormat format) {
  if (!image->isContinuous()) *image = image->clone();
  vita::msg::VideoFrame frame;
  frame.width = image->cols;
  frame.height = image->rows;
  frame.stride = static_cast<int>(image->step[0]);
  frame.format = format;
  const auto* bytes = reinterpret_cast<const std::byte*>(image->data);
  const std::size_t size = image->step[0] * static_cast<std::size_t>(image->rows);
  frame.pixels = vita::Blob(std::shared_ptr<const void>(image, image.get()), bytes, size);
  return frame;
}

// The same for a Mat the caller keeps using: the frame shares its pixels (cv::Mat's own
// reference count keeps them alive).
inline vita::msg::VideoFrame frame_of(const cv::Mat& image, vita::msg::PixelFormat format) {
  return frame_of(std::make_shared<cv::Mat>(image), format);
}

// A view of the frame's pixels as a cv::Mat (no copy: valid while the frame's Blob lives).
inline cv::Mat frame_mat(const vita::msg::VideoFrame& frame) {
  const int type = frame.format == vita::msg::PixelFormat::gray8 ? CV_8UC1
                   : frame.format == vita::msg::PixelFormat::rgba8 || frame.format == vita::msg::PixelFormat::bgra8
                       ? CV_8UC4
                       : CV_8UC3;
  // OpenCV wants a non-const pointer; nothing here writes through it.
  auto* data = const_cast<std::byte*>(frame.pixels.data());
  return cv::Mat(frame.height, frame.width, type, data, static_cast<std::size_t>(frame.stride));
}

}  // namespace vita::vision
