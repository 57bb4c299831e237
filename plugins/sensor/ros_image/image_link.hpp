// A sensor_msgs/Image subscription behind an interface free of ROS message types: ROS 1's
// message headers need C++17 (plugins/actuator/qtrobot/robot_link.hpp says why), so
// image_link.cpp is compiled as C++17 and the node (ros_image.cpp) as C++20.
#pragma once

#include <vita_ros/node.hpp>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace ros_image {

// One sensor_msgs/Image as it arrived; `owner` keeps the message (and `data`) alive.
struct RawImage {
  std::uint32_t width = 0, height = 0, step = 0;
  std::string encoding;
  bool big_endian = false;
  std::uint32_t seq = 0;
  std::int64_t stamp_ns = 0;
  std::shared_ptr<const void> owner;
  const std::byte* data = nullptr;
  std::size_t size = 0;
};

class ImageLink {
 public:
  // `on_image` runs on the ROS spinner's threads.
  ImageLink(vita::ros::Node& node, std::string topic, std::function<void(RawImage)> on_image);
  ~ImageLink();
  ImageLink(const ImageLink&) = delete;
  ImageLink& operator=(const ImageLink&) = delete;
  // Subscribes again: a restarted master knows no subscriber, and would tell no publisher.
  void resubscribe();
  int publishers() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ros_image
