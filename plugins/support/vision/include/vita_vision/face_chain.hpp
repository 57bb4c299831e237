// The whole face chain on one image in process, for `vita face` and vita_bench: detection,
// the coachee tracker, landmarks and head pose, the expression network and the circumplex.
// The plugins run the same pieces on the bus (detector.face -> detector.face_landmarks ->
// detector.face_expression); this is their sum without the bus, so the CLI reports and the
// benchmark measures exactly what the pipeline computes.
#pragma once

#include "vita_face_net/circumplex.hpp"
#include "vita_face_net/expression_net.hpp"
#include "vita_vision/face_box.hpp"
#include "vita_vision/face_detector.hpp"
#include "vita_vision/face_landmarks.hpp"

#include <vita/messages.hpp>

#include <filesystem>
#include <optional>
#include <vector>

namespace vita::vision {

// Where the face-api expression model is: `explicit_dir` if given (unchecked: loading it names
// what is wrong), else the first of `candidates` that holds the manifest. Throws
// vita::face_net::ModelError naming every place looked.
std::filesystem::path find_expression_model(const std::filesystem::path& explicit_dir,
                                            const std::vector<std::filesystem::path>& candidates);

struct FaceResult {
  Detection detection;
  bool coachee = false;
  Landmarks landmarks;
  HeadPose pose;
  vita::face_net::Expressions expressions{};
  vita::face_net::Affect affect;
};

struct FaceChainOptions {
  DetectorOptions detector;
  TrackerOptions tracker;
  FinderOptions finder;
  std::filesystem::path shape_model = kDefaultShapeModel;
  std::filesystem::path expression_model_dir;
  double focal_px = 0;
  bool coachee_only = false;  // landmarks and expression for the coachee only (the pipeline's wiring)
};

class FaceChain {
 public:
  // Loads the models (the SSD's too with that backend); throws ModelFileError or
  // vita::face_net::ModelError naming the file.
  explicit FaceChain(const FaceChainOptions& options);

  // Every face of the frame (or the coachee only, by the options), best detection first,
  // found as detector.face finds them (tracked region between full scans: FinderOptions).
  std::vector<FaceResult> run(const vita::msg::VideoFrame& frame);

  // Forgets the coachee, so the next frame chooses afresh (unrelated photos).
  void reset_tracking() { finder_.reset(); }

  // The stages alone, for the benchmark.
  std::vector<Detection> detect(const vita::msg::VideoFrame& frame) { return finder_.detector().detect(frame); }
  FaceDetector& detector() { return finder_.detector(); }
  // The landmarks of a box of this chain's detector (calibrated as detector.face_landmarks
  // calibrates that backend's boxes).
  Landmarks landmarks(const cv::Mat& gray, const cv::Rect2d& box) const {
    return predictor_.predict(gray, calibration_.apply(box));
  }
  vita::face_net::Expressions expressions(const vita::msg::VideoFrame& frame, const FaceBox& box);

 private:
  FaceChainOptions options_;
  CoacheeFinder finder_;  // what run() uses: detection and tracking as detector.face does
  LandmarkPredictor predictor_;
  BoxCalibration calibration_;  // the detector's boxes to the predictor's
  vita::face_net::ExpressionNet net_;
};

}  // namespace vita::vision
