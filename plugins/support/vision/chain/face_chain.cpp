#include "vita_vision/face_chain.hpp"

#include <algorithm>
#include <cmath>

namespace vita::vision {

namespace fs = std::filesystem;

fs::path find_expression_model(const fs::path& explicit_dir, const std::vector<fs::path>& candidates) {
  return find_face_api_model(explicit_dir, candidates, "face_expression_model-weights_manifest.json");
}

FaceChain::FaceChain(const FaceChainOptions& options)
    : options_(options),
      finder_(options.detector, options.tracker, options.finder),
      predictor_(options.shape_model),
      calibration_(landmark_box_calibration(options.detector.backend)),
      net_(vita::face_net::ExpressionNet::load(options.expression_model_dir)) {}

vita::face_net::Expressions FaceChain::expressions(const vita::msg::VideoFrame& frame, const FaceBox& box) {
  const auto crop = crop_rgb(frame, box);
  if (crop.width < 1 || crop.height < 1) return {};
  return net_.predict(crop);
}

std::vector<FaceResult> FaceChain::run(const vita::msg::VideoFrame& frame) {
  const cv::Mat gray = frame_gray(frame);
  const auto result = finder_.find(frame);
  const auto& found = result.faces;
  const auto& coachee = result.coachee;
  std::vector<FaceResult> out;
  for (std::size_t i = 0; i < found.size(); ++i) {
    const bool is_coachee = coachee && *coachee == i;
    if (options_.coachee_only && !is_coachee) continue;
    FaceResult r;
    r.detection = found[i];
    r.coachee = is_coachee;
    r.landmarks = landmarks(gray, found[i].box);
    r.pose = estimate_head_pose(r.landmarks, gray.size(), options_.focal_px);
    FaceBox box;
    box.x = found[i].box.x;
    box.y = found[i].box.y;
    box.width = found[i].box.width;
    box.height = found[i].box.height;
    r.expressions = expressions(frame, box);
    r.affect = vita::face_net::to_affect(r.expressions);
    out.push_back(r);
  }
  return out;
}

}  // namespace vita::vision
