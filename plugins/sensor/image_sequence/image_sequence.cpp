// sensor.image_sequence: still images played as video frames at a set rate, for tests,
// replays of recorded frames and pre-cropped face sequences. Each image is decoded (OpenCV
// imread) when its frame is due, so a long sequence is never held in memory at once.
#include "vita_vision/mat_frame.hpp"

#include <vita/vita.hpp>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

class ImageSequence final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("sensor.image_sequence", vita::Kind::sensor,
                     "Images from a folder or a list played as video frames at a set rate");
    c.version = "0.1.0";
    c.output("frames", "video", "One frame per image, in the chosen pixel format");
    c.param("folder", vita::ParamType::path,
            "Folder of images; without `files`, every image in it (by `extensions`) in name order")
        .def("");
    c.param("files", vita::ParamType::string_list,
            "Images in play order; relative ones are taken from `folder`, or from the working directory without it")
        .def(nlohmann::json::array());
    c.param("extensions", vita::ParamType::string_list, "File name endings that count as images when scanning `folder`")
        .def(
            nlohmann::json::array({".jpg", ".jpeg", ".png", ".bmp", ".ppm", ".pgm", ".pnm", ".tif", ".tiff", ".webp"}));
    c.param("fps", vita::ParamType::number, "Frames per second").def(10.0).range(0.01, 1000.0);
    c.param("format", vita::ParamType::string, "Pixel format of the frames")
        .def("bgr8")
        .one_of({"bgr8", "rgb8", "gray8"});
    c.param("loop", vita::ParamType::boolean, "Start again after the last image").def(false);
    c.param("stop_at_end", vita::ParamType::boolean, "Ask the pipeline to stop after the last image").def(false);
    return c;
  }

  void configure(const vita::Params& p) override {
    const fs::path folder = p.get<std::string>("folder");
    std::error_code ec;
    if (!folder.empty() && !fs::is_directory(folder, ec))
      throw vita::ConfigError("folder", "folder " + folder.string() + " does not exist or is not a directory");
    for (const auto& f : p.get<std::vector<std::string>>("files")) {
      const fs::path file = fs::path(f).is_absolute() || folder.empty() ? fs::path(f) : folder / f;
      files_.push_back(file);
    }
    if (files_.empty() && !folder.empty()) {
      std::vector<std::string> extensions;
      for (const auto& e : p.get<std::vector<std::string>>("extensions")) extensions.push_back(lower(e));
      for (const auto& entry : fs::directory_iterator(folder)) {
        if (!entry.is_regular_file()) continue;
        const std::string name = lower(entry.path().filename().string());
        for (const auto& e : extensions) {
          if (name.size() >= e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0) {
            files_.push_back(entry.path());
            break;
          }
        }
      }
      std::sort(files_.begin(), files_.end());
      if (files_.empty())
        throw vita::ConfigError(
            "folder", "folder " + folder.string() + " has no images ending in " + nlohmann::json(extensions).dump());
    }
    if (files_.empty()) throw vita::ConfigError("files", "no images: give `folder`, `files` or both");
    for (const auto& file : files_) {
      if (!fs::is_regular_file(file, ec))
        throw vita::ConfigError("files", "image " + file.string() + " does not exist");
      if (!cv::haveImageReader(file.string()))
        throw vita::ConfigError("files", "image " + file.string() + " is not in a format OpenCV can read");
    }
    const auto format = p.get<std::string>("format");
    format_ = format == "rgb8"    ? vita::msg::PixelFormat::rgb8
              : format == "gray8" ? vita::msg::PixelFormat::gray8
                                  : vita::msg::PixelFormat::bgr8;
    period_ = std::chrono::nanoseconds(static_cast<long long>(1e9 / p.get<double>("fps")));
    loop_ = p.get<bool>("loop");
    stop_at_end_ = p.get<bool>("stop_at_end");
  }

  void start(vita::Context& ctx) override {
    ctx.log().info("{} image(s), one every {:.1f} ms", files_.size(), period_.count() / 1e6);
    ctx.add_timer(period_);
  }

  void on_timer(vita::Context& ctx, int) override {
    if (next_ >= files_.size()) {
      if (!loop_) {
        if (stop_at_end_ && !stop_asked_) {
          stop_asked_ = true;
          ctx.request_stop("image sequence finished");
        }
        return;
      }
      next_ = 0;
    }
    const fs::path& file = files_[next_++];
    auto image = std::make_shared<cv::Mat>(
        cv::imread(file.string(), format_ == vita::msg::PixelFormat::gray8 ? cv::IMREAD_GRAYSCALE : cv::IMREAD_COLOR));
    if (image->empty()) throw std::runtime_error("image " + file.string() + ": OpenCV could not decode it");
    if (format_ == vita::msg::PixelFormat::rgb8) cv::cvtColor(*image, *image, cv::COLOR_BGR2RGB);
    // The frame's pixels are the decoded image itself; the Blob keeps it alive.
    ctx.publish("frames", vita::vision::frame_of(std::move(image), format_).to_message());
  }

 private:
  std::vector<fs::path> files_;
  vita::msg::PixelFormat format_ = vita::msg::PixelFormat::bgr8;
  std::chrono::nanoseconds period_{100'000'000};
  bool loop_ = false, stop_at_end_ = false, stop_asked_ = false;
  std::size_t next_ = 0;
};

}  // namespace

VITA_PLUGIN(ImageSequence)
