#include "vita_vision/face_chain.hpp"

#include <algorithm>
#include <cmath>

namespace vita_vision {

namespace fs = std::filesystem;

vita_face::RgbImage crop_rgb(const vita::msg::VideoFrame& frame, const FaceBox& box) {
  const int x0 = std::clamp(static_cast<int>(std::floor(box.x)), 0, frame.width);
  const int y0 = std::clamp(static_cast<int>(std::floor(box.y)), 0, frame.height);
  const int x1 = std::clamp(static_cast<int>(std::floor(box.x + box.width)), 0, frame.width);
  const int y1 = std::clamp(static_cast<int>(std::floor(box.y + box.height)), 0, frame.height);
  vita_face::RgbImage crop;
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

fs::path find_expression_model(const fs::path& explicit_dir, const std::vector<fs::path>& candidates) {
  const char* manifest = "face_expression_model-weights_manifest.json";
  std::error_code ec;
  if (!explicit_dir.empty()) return explicit_dir;  // ExpressionNet::load names what is wrong with it
  std::string looked;
  for (const auto& dir : candidates) {
    if (fs::is_regular_file(dir / manifest, ec)) return dir;
    looked += (looked.empty() ? "" : ", ") + dir.string();
  }
  throw vita_face::ModelError("the face-api expression model is missing (looked in " + looked +
                              "); run `npm ci` in plugins/detector/face_expression and rebuild");
}

FaceChain::FaceChain(const FaceChainOptions& options)
    : options_(options),
      detector_(options.detector),
      finder_(options.detector, options.tracker, options.finder),
      predictor_(options.shape_model),
      net_(vita_face::ExpressionNet::load(options.expression_model_dir)) {}

vita_face::Expressions FaceChain::expressions(const vita::msg::VideoFrame& frame, const FaceBox& box) {
  const auto crop = crop_rgb(frame, box);
  if (crop.width < 1 || crop.height < 1) return {};
  return net_.predict(crop);
}

std::vector<FaceResult> FaceChain::run(const vita::msg::VideoFrame& frame) {
  const cv::Mat gray = frame_gray(frame);
  const auto result = finder_.find(gray);
  const auto& found = result.faces;
  const auto& coachee = result.coachee;
  std::vector<FaceResult> out;
  for (std::size_t i = 0; i < found.size(); ++i) {
    const bool is_coachee = coachee && *coachee == i;
    if (options_.coachee_only && !is_coachee) continue;
    FaceResult r;
    r.detection = found[i];
    r.coachee = is_coachee;
    r.landmarks = predictor_.predict(gray, found[i].box);
    r.pose = estimate_head_pose(r.landmarks, gray.size(), options_.focal_px);
    FaceBox box;
    box.x = found[i].box.x;
    box.y = found[i].box.y;
    box.width = found[i].box.width;
    box.height = found[i].box.height;
    r.expressions = expressions(frame, box);
    r.affect = vita_face::to_affect(r.expressions);
    out.push_back(r);
  }
  return out;
}

}  // namespace vita_vision
