// Shared by the face tests: where face-api's npm package is, and face crops cut from the demo
// photos it ships (demo/sample1-6.jpg) with fixed boxes.
#pragma once

#include "vita_face_net/expression_net.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace face_test {

inline std::filesystem::path face_api_dir() { return VITA_FACE_API_DIR; }
inline std::filesystem::path model_dir() { return face_api_dir() / "model"; }

// One face in a demo photo; `look` is what a person sees in the crop (checked by eye), which
// the valence tests rely on: "smiling", "downcast" (eyes and mouth down, unsmiling) or "other".
struct SampleCrop {
  int sample;  // demo/sample<N>.jpg
  int x, y, width, height;
  const char* look;
};

// Boxes placed around the faces of the demo photos (non-square, as face detections are; one
// smaller than 112 px so that the resize upsamples).
inline const std::vector<SampleCrop>& sample_crops() {
  static const std::vector<SampleCrop> crops = {
      {1, 1476, 199, 203, 241, "smiling"},  {1, 414, 355, 177, 240, "other"},    {1, 838, 421, 186, 228, "downcast"},
      {2, 1447, 153, 194, 242, "downcast"}, {2, 902, 220, 151, 233, "downcast"}, {2, 361, 126, 153, 259, "other"},
      {3, 585, 329, 199, 271, "other"},     {3, 1514, 292, 170, 280, "other"},   {4, 664, 53, 187, 258, "other"},
      {4, 257, 185, 162, 245, "other"},     {5, 1113, 198, 158, 236, "smiling"}, {5, 1406, 390, 165, 271, "other"},
      {6, 1180, 305, 188, 280, "other"},    {6, 250, 468, 210, 291, "other"},    {1, 1530, 260, 90, 101, "other"},
  };
  return crops;
}

inline std::string describe(const SampleCrop& c) {
  return "sample" + std::to_string(c.sample) + ".jpg box (" + std::to_string(c.x) + "," + std::to_string(c.y) + ") " +
         std::to_string(c.width) + "x" + std::to_string(c.height);
}

// The crop's pixels, as an RGB cv::Mat (8-bit, 3 channels).
inline cv::Mat crop_mat(const SampleCrop& c) {
  const auto file = face_api_dir() / "demo" / ("sample" + std::to_string(c.sample) + ".jpg");
  const cv::Mat bgr = cv::imread(file.string(), cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error(file.string() + ": cannot read (run npm ci in the plugin folder)");
  cv::Mat rgb;
  cv::cvtColor(bgr(cv::Rect(c.x, c.y, c.width, c.height)), rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

inline vita::face_net::RgbImage to_rgb_image(const cv::Mat& rgb) {
  vita::face_net::RgbImage im;
  im.width = rgb.cols;
  im.height = rgb.rows;
  im.pixels.reserve(static_cast<std::size_t>(rgb.cols) * rgb.rows * 3);
  for (int y = 0; y < rgb.rows; ++y) {
    const auto* row = rgb.ptr<unsigned char>(y);
    for (int i = 0; i < rgb.cols * 3; ++i) im.pixels.push_back(row[i]);
  }
  return im;
}

inline vita::face_net::RgbImage crop(const SampleCrop& c) { return to_rgb_image(crop_mat(c)); }

// Binary PPM (P6), the format the Node reference reads.
inline void write_ppm(const std::filesystem::path& file, const cv::Mat& rgb) {
  std::ofstream out(file, std::ios::binary);
  out << "P6\n" << rgb.cols << " " << rgb.rows << "\n255\n";
  for (int y = 0; y < rgb.rows; ++y) out.write(rgb.ptr<char>(y), static_cast<std::streamsize>(rgb.cols) * 3);
  if (!out) throw std::runtime_error(file.string() + ": cannot write");
}

}  // namespace face_test
