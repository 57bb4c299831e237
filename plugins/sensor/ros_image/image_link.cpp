#include "image_link.hpp"

#include <sensor_msgs/Image.h>

#include <mutex>

namespace ros_image {

struct ImageLink::Impl {
  vita::ros::Node& node;
  std::string topic;
  std::function<void(RawImage)> on_image;
  std::mutex mutex;
  ros::Subscriber subscriber;

  Impl(vita::ros::Node& n, std::string t, std::function<void(RawImage)> f)
      : node(n), topic(std::move(t)), on_image(std::move(f)) {}

  void take(const sensor_msgs::ImageConstPtr& m) {
    RawImage image;
    image.width = m->width;
    image.height = m->height;
    image.step = m->step;
    image.encoding = m->encoding;
    image.big_endian = m->is_bigendian != 0;
    image.seq = m->header.seq;
    image.stamp_ns = static_cast<std::int64_t>(m->header.stamp.toNSec());
    // The pixels stay in the message: the frame's blob shares it rather than copying it.
    image.owner = std::shared_ptr<const void>(m.get(), [keep = m](const void*) {});
    image.data = reinterpret_cast<const std::byte*>(m->data.data());
    image.size = m->data.size();
    on_image(std::move(image));
  }

  void subscribe() {
    std::lock_guard lock(mutex);
    subscriber.shutdown();
    // A queue of 2: a frame that waits is stale; the node keeps only the newest anyway.
    subscriber =
        node.handle().subscribe<sensor_msgs::Image>(topic, 2, &Impl::take, this, ros::TransportHints().tcpNoDelay());
  }
};

ImageLink::ImageLink(vita::ros::Node& node, std::string topic, std::function<void(RawImage)> on_image)
    : impl_(std::make_unique<Impl>(node, std::move(topic), std::move(on_image))) {
  impl_->subscribe();
}

ImageLink::~ImageLink() {
  std::lock_guard lock(impl_->mutex);
  impl_->subscriber.shutdown();
}

void ImageLink::resubscribe() { impl_->subscribe(); }

int ImageLink::publishers() const { return static_cast<int>(impl_->subscriber.getNumPublishers()); }

}  // namespace ros_image
