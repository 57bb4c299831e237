// sensor.ros_image: a ROS 1 camera (the QTrobot's /camera/color/image_raw) as VITA video frames.
#include "image_link.hpp"

#include <vita/vita.hpp>

#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <vector>

namespace {

using json = nlohmann::json;
using ros_image::RawImage;

std::optional<vita::msg::PixelFormat> format_of(const std::string& encoding) {
  // sensor_msgs::image_encodings' names of the 8-bit formats VITA's frames carry.
  static const std::map<std::string, vita::msg::PixelFormat> formats = {{"rgb8", vita::msg::PixelFormat::rgb8},
                                                                        {"bgr8", vita::msg::PixelFormat::bgr8},
                                                                        {"mono8", vita::msg::PixelFormat::gray8},
                                                                        {"rgba8", vita::msg::PixelFormat::rgba8},
                                                                        {"bgra8", vita::msg::PixelFormat::bgra8}};
  const auto f = formats.find(encoding);
  if (f == formats.end()) return std::nullopt;
  return f->second;
}

// The frame for an image, or why it cannot be one.
std::string check(const RawImage& image, std::optional<vita::msg::PixelFormat> format) {
  if (!format)
    return "encoding \"" + image.encoding +
           "\" is not one of rgb8, bgr8, mono8, rgba8, bgra8 (a Bayer, YUV, 16-bit or float camera needs a "
           "conversion to one of them first, such as image_proc's debayer)";
  if (image.width == 0 || image.height == 0)
    return "an empty image (" + std::to_string(image.width) + " x " + std::to_string(image.height) + ")";
  const std::uint64_t row =
      std::uint64_t{image.width} * static_cast<std::uint64_t>(vita::msg::bytes_per_pixel(*format));
  if (image.step < row)
    return "step " + std::to_string(image.step) + " is less than width x bytes per pixel = " + std::to_string(row);
  const std::uint64_t needed = std::uint64_t{image.step} * image.height;
  if (image.size < needed)
    return "data holds " + std::to_string(image.size) + " bytes, less than step x height = " + std::to_string(needed);
  return "";
}

class RosImage final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("sensor.ros_image", vita::Kind::sensor,
                     "Frames from a ROS 1 sensor_msgs/Image topic (rgb8, bgr8, mono8, rgba8, bgra8; any row step)");
    c.output("frames", "video", "One message per image taken (the newest, when images come faster than read)");
    c.output("status", "event",
             "bad_image (an image that cannot be a frame: its encoding, step or size), ros_master_lost, "
             "ros_master_back");
    c.param("topic", vita::ParamType::string, "The sensor_msgs/Image topic").def("/camera/color/image_raw");
    c.param("master_uri", vita::ParamType::string, "The ROS master; \"\": $ROS_MASTER_URI, else http://localhost:11311")
        .def("");
    c.param("ros_ip", vita::ParamType::string, "This PC's address as the camera's PC reaches it (ROS_IP)").def("");
    c.param("master_wait_s", vita::ParamType::number, "How long to wait for the master at start")
        .def(10.0)
        .range(0.1, 600.0);
    c.param("poll_ms", vita::ParamType::integer, "How often the newest image is looked for").def(5).range(1, 1000);
    c.param("frames", vita::ParamType::integer, "Ask the pipeline to stop after this many frames (0: never)")
        .def(0)
        .at_least(0);
    return c;
  }

  void configure(const vita::Params& p) override {
    topic_ = p.get<std::string>("topic");
    vita::ros::MasterOptions options;
    options.master_uri = p.get<std::string>("master_uri");
    options.ip = p.get<std::string>("ros_ip");
    options.wait_s = p.get<double>("master_wait_s");
    poll_ = std::chrono::milliseconds(p.get<int>("poll_ms"));
    stop_after_ = p.get<std::int64_t>("frames");
    try {
      node_ = vita::ros::Node::join(options);
    } catch (const std::exception& e) {
      throw vita::ConfigError("master_uri", e.what());
    }
  }

  void start(vita::Context& ctx) override {
    link_ = std::make_unique<ros_image::ImageLink>(*node_, topic_, [this](RawImage image) {
      std::lock_guard lock(mutex_);
      if (newest_) ++overtaken_;
      newest_ = std::move(image);
    });
    listener_ = node_->listen([this](const vita::ros::MasterChange& change) {
      if (change.up) link_->resubscribe();
      std::lock_guard lock(mutex_);
      changes_.push_back(change);
    });
    ctx.add_timer(poll_);
  }

  void on_timer(vita::Context& ctx, int) override {
    std::optional<RawImage> image;
    std::vector<vita::ros::MasterChange> changes;
    {
      std::lock_guard lock(mutex_);
      image.swap(newest_);
      changes.swap(changes_);
    }
    for (const auto& c : changes) {
      if (c.up) ctx.log().warn("the ROS master at {} answers again; subscribed to {} again", c.master_uri, topic_);
      else ctx.log().warn("lost the ROS master at {}; frames wait for it", c.master_uri);
      publish_status(ctx, c.up ? "ros_master_back" : "ros_master_lost", {{"master_uri", c.master_uri}});
    }
    if (!image || stopped_) return;
    const auto format = format_of(image->encoding);
    if (const auto error = check(*image, format); !error.empty()) {
      ++bad_;
      // Once per kind of fault: a camera sends the same wrong images many times a second.
      if (reported_.insert(error).second) {
        ctx.log().warn("{}: image {} cannot be a frame: {}; such images are dropped", topic_, image->seq, error);
        publish_status(ctx, "bad_image", {{"topic", topic_}, {"encoding", image->encoding}, {"error", error}});
      }
      return;
    }
    vita::msg::VideoFrame frame;
    frame.width = static_cast<int>(image->width);
    frame.height = static_cast<int>(image->height);
    frame.stride = static_cast<int>(image->step);
    frame.format = *format;
    frame.pixels = vita::Blob(image->owner, image->data, std::size_t{image->step} * image->height);
    auto message = frame.to_message();
    // The camera's own seq and stamp (the acquisition time, ROS's clock): what a record lines
    // the frame up with, and where a latency from the camera starts. Readers skip unknown keys.
    message.body.edit()["ros"] = {{"seq", image->seq}, {"stamp_ns", image->stamp_ns}};
    ctx.publish("frames", std::move(message));
    if (stop_after_ > 0 && ++published_ >= stop_after_) {
      stopped_ = true;
      ctx.request_stop("published " + std::to_string(published_) + " frames");
    }
  }

  void stop(vita::Context& ctx) override {
    if (bad_ > 0) ctx.log().warn("{}: {} image(s) dropped as unusable", topic_, bad_);
    release();
  }

  ~RosImage() override { release(); }

 private:
  void publish_status(vita::Context& ctx, const std::string& label, json data) {
    vita::msg::Event e;
    e.label = label;
    e.data = std::move(data);
    ctx.publish("status", e.to_message());
  }

  void release() {
    if (node_) node_->unlisten(listener_);
    link_.reset();
    node_.reset();
  }

  std::string topic_;
  std::chrono::milliseconds poll_{5};
  std::int64_t stop_after_ = 0, published_ = 0, bad_ = 0, overtaken_ = 0;
  bool stopped_ = false;
  std::shared_ptr<vita::ros::Node> node_;
  std::unique_ptr<ros_image::ImageLink> link_;
  int listener_ = 0;
  std::set<std::string> reported_;

  std::mutex mutex_;
  std::optional<RawImage> newest_;
  std::vector<vita::ros::MasterChange> changes_;
};

}  // namespace

VITA_PLUGIN(RosImage)
