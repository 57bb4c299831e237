// sensor.camera: video frames from OpenCV's VideoCapture, from a camera device, a video file or
// a stream URL. Live sources (device, URL) are read by a capture thread that always holds the
// newest frame, so a slow consumer sees fresh frames rather than the driver's backlog; a file is
// played at its own rate (or `fps`) one frame per timer tick, so no frame is skipped.
// Each frame's pixels are the decoded cv::Mat itself, wrapped in the message's Blob (no copy).
#include "vita_vision/mat_frame.hpp"

#include <vita/vita.hpp>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace {

namespace fs = std::filesystem;
using vita::msg::PixelFormat;

class Camera final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("sensor.camera", vita::Kind::sensor,
                     "Video frames from a camera device, a video file or a stream URL (OpenCV VideoCapture)");
    c.version = "0.1.0";
    c.output("frames", "video", "One message per captured frame, in the chosen pixel format");
    c.output("source", "event",
             "Once, before the first frame: `opened` with the source, its frame size and its own frame rate");
    c.param("device", vita::ParamType::integer, "Camera device index (/dev/video<N>); -1: use `file` or `url`")
        .def(-1)
        .range(-1, 255);
    c.param("file", vita::ParamType::path, "Video file to play (any container and codec OpenCV's FFmpeg reads)")
        .def("");
    c.param("url", vita::ParamType::string, "Stream URL (rtsp://, http://, udp://, ...) read through FFmpeg").def("");
    c.param("width", vita::ParamType::integer,
            "Frame width in pixels: asked of a device; frames of another width are resized (0: as the source delivers)")
        .def(0)
        .range(0, 8192);
    c.param("height", vita::ParamType::integer, "Frame height in pixels, as `width` (0: as the source delivers)")
        .def(0)
        .range(0, 8192);
    c.param("fps", vita::ParamType::number,
            "Frames per second: asked of a device, the playback rate of a file (0: the file's own rate, 25 if it has "
            "none)")
        .def(0.0)
        .range(0.0, 1000.0);
    c.param("format", vita::ParamType::string, "Pixel format of the frames")
        .def("bgr8")
        .one_of({"bgr8", "rgb8", "gray8"});
    c.param("loop", vita::ParamType::boolean, "File: start again after the last frame").def(false);
    c.param("stop_at_end", vita::ParamType::boolean, "File or stream: ask the pipeline to stop when it ends")
        .def(false);
    return c;
  }

  void configure(const vita::Params& p) override {
    const int device = p.get<int>("device");
    const std::string file = p.get<std::string>("file");
    const std::string url = p.get<std::string>("url");
    const int sources = (device >= 0) + !file.empty() + !url.empty();
    if (sources != 1)
      throw vita::ConfigError(sources == 0 ? "device" : "file",
                              "give exactly one of `device` (>= 0), `file` or `url`; got " + std::to_string(sources) +
                                  (sources == 0 ? " (device = -1, file and url empty)" : ""));
    width_ = p.get<int>("width");
    height_ = p.get<int>("height");
    const double fps = p.get<double>("fps");
    const auto format = p.get<std::string>("format");
    format_ = format == "rgb8" ? PixelFormat::rgb8 : format == "gray8" ? PixelFormat::gray8 : PixelFormat::bgr8;
    loop_ = p.get<bool>("loop");
    stop_at_end_ = p.get<bool>("stop_at_end");

    if (device >= 0) {
      live_ = true;
      source_ = "camera device " + std::to_string(device) + " (/dev/video" + std::to_string(device) + ")";
      if (!capture_.open(device, cv::CAP_V4L2))
        throw vita::ConfigError("device",
                                source_ + " could not be opened: no such device, or it is busy or not a camera");
      // Requests only: a driver picks the nearest mode it has, and frames of another size are
      // resized below.
      if (width_ > 0) capture_.set(cv::CAP_PROP_FRAME_WIDTH, width_);
      if (height_ > 0) capture_.set(cv::CAP_PROP_FRAME_HEIGHT, height_);
      if (fps > 0) capture_.set(cv::CAP_PROP_FPS, fps);
    } else if (!file.empty()) {
      source_ = "video file " + file;
      std::error_code ec;
      if (!fs::is_regular_file(file, ec)) throw vita::ConfigError("file", source_ + " does not exist");
      if (!capture_.open(file, cv::CAP_FFMPEG))
        throw vita::ConfigError("file", source_ + " could not be opened as a video (no reader for its format)");
    } else {
      live_ = true;
      source_ = "stream " + url;
      if (!capture_.open(url, cv::CAP_FFMPEG))
        throw vita::ConfigError("url", source_ + " could not be opened (unreachable, or not a stream FFmpeg reads)");
    }
    // A source that opens but yields nothing (a device without a driver stream, a file with no
    // video track) fails now rather than after the pipeline has started.
    cv::Mat first;
    if (!capture_.read(first) || first.empty())
      throw vita::ConfigError(device >= 0     ? "device"
                              : !file.empty() ? "file"
                                              : "url",
                              source_ + " opened but delivered no frame");
    first_ = std::make_shared<cv::Mat>(std::move(first));
    // A file's own rate times its frames (a reader of `source` counts frames over it), whatever
    // `fps` plays it at.
    own_rate_ = capture_.get(cv::CAP_PROP_FPS);
    if (!(own_rate_ > 0 && own_rate_ <= 1000)) own_rate_ = 0;

    double rate = fps;
    if (rate <= 0) rate = own_rate_;
    if (!(rate > 0 && rate <= 1000)) rate = 25.0;
    rate_ = rate;
    period_ = std::chrono::nanoseconds(static_cast<long long>(1e9 / rate));
  }

  void start(vita::Context& ctx) override {
    ctx.log().info("{}: {}x{} at {:.2f} fps{}", source_, first_->cols, first_->rows, rate_,
                   live_ ? " (live: newest frame kept)" : "");
    vita::msg::Event opened;
    opened.label = "opened";
    opened.data = {{"source", source_},
                   {"live", live_},
                   {"width", first_->cols},
                   {"height", first_->rows},
                   {"own_fps", own_rate_ > 0 ? own_rate_ : 25.0},
                   {"own_fps_stated", own_rate_ > 0},
                   {"fps", rate_}};
    ctx.publish("source", opened.to_message());
    if (live_) {
      {
        std::lock_guard lock(mutex_);
        latest_ = first_;
        fresh_ = true;
      }
      first_.reset();
      running_ = true;
      reader_ = std::thread([this] { capture_loop(); });
      // Polls four times per frame period, so a new frame waits a quarter period at most.
      ctx.add_timer(period_ / 4);
    } else {
      ctx.add_timer(period_);
    }
  }

  void on_timer(vita::Context& ctx, int) override {
    if (live_) {
      std::shared_ptr<cv::Mat> frame;
      bool ended = false;
      {
        std::lock_guard lock(mutex_);
        if (fresh_) frame = latest_;
        fresh_ = false;
        ended = ended_;
      }
      if (frame) publish(ctx, std::move(frame));
      if (ended) finish(ctx, "the stream ended");
      return;
    }
    if (done_) return;
    std::shared_ptr<cv::Mat> frame = std::move(first_);
    if (!frame) {
      frame = std::make_shared<cv::Mat>();
      if (!capture_.read(*frame) || frame->empty()) {
        if (!loop_ || !capture_.set(cv::CAP_PROP_POS_FRAMES, 0) || !capture_.read(*frame) || frame->empty()) {
          finish(ctx, "end of " + source_);
          return;
        }
      }
    }
    publish(ctx, std::move(frame));
  }

  void stop(vita::Context& ctx) override {
    running_ = false;
    if (reader_.joinable()) reader_.join();
    capture_.release();
    ctx.log().info(
        "{}: {} frame(s) published{}", source_, published_,
        live_ ? ", " + std::to_string(captured_.load() - published_) + " newer ones replaced older before publishing"
              : std::string());
  }

  ~Camera() override {
    running_ = false;
    if (reader_.joinable()) reader_.join();
  }

 private:
  void capture_loop() {
    while (running_) {
      auto frame = std::make_shared<cv::Mat>();
      if (!capture_.read(*frame) || frame->empty()) {
        std::lock_guard lock(mutex_);
        ended_ = true;
        return;
      }
      ++captured_;
      std::lock_guard lock(mutex_);
      latest_ = std::move(frame);
      fresh_ = true;
    }
  }

  void finish(vita::Context& ctx, const std::string& why) {
    if (done_) return;
    done_ = true;
    ctx.log().info("{}", why);
    if (stop_at_end_) ctx.request_stop(why);
  }

  void publish(vita::Context& ctx, std::shared_ptr<cv::Mat> image) {
    // Decoders deliver BGR (or gray for some sources); convert and resize only when asked.
    if (image->channels() == 1 && format_ != PixelFormat::gray8) cv::cvtColor(*image, *image, cv::COLOR_GRAY2BGR);
    if (image->channels() == 4) cv::cvtColor(*image, *image, cv::COLOR_BGRA2BGR);
    if (format_ == PixelFormat::gray8 && image->channels() == 3) cv::cvtColor(*image, *image, cv::COLOR_BGR2GRAY);
    if (format_ == PixelFormat::rgb8) cv::cvtColor(*image, *image, cv::COLOR_BGR2RGB);
    const int w = width_ > 0 ? width_ : image->cols;
    const int h = height_ > 0 ? height_ : image->rows;
    if (w != image->cols || h != image->rows) {
      cv::Mat resized;
      cv::resize(*image, resized, cv::Size(w, h), 0, 0, cv::INTER_AREA);
      *image = std::move(resized);
    }
    ctx.publish("frames", vita::vision::frame_of(std::move(image), format_).to_message());
    ++published_;
  }

  cv::VideoCapture capture_;
  std::string source_;
  bool live_ = false, loop_ = false, stop_at_end_ = false, done_ = false;
  int width_ = 0, height_ = 0;
  double rate_ = 25.0;
  PixelFormat format_ = PixelFormat::bgr8;
  std::chrono::nanoseconds period_{40'000'000};
  std::shared_ptr<cv::Mat> first_;  // read at configure; published first
  double own_rate_ = 0;             // the source's own frame rate; 0 when it states none

  // Live sources: the capture thread's newest frame.
  std::thread reader_;
  std::atomic<bool> running_{false};
  std::atomic<std::size_t> captured_{1};  // the frame read at configure counts
  std::mutex mutex_;
  std::shared_ptr<cv::Mat> latest_;
  bool fresh_ = false, ended_ = false;
  std::size_t published_ = 0;
};

}  // namespace

VITA_PLUGIN(Camera)
