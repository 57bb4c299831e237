// 68 facial landmarks with dlib's shape predictor (an ensemble of regression trees, Kazemi and
// Sullivan 2014, trained on iBUG 300-W; Debian's libdlib-data ships the model), and head pose
// from them by cv::solvePnP against a generic 3D face.
#pragma once

#include "vita_vision/face_detector.hpp"

#include <opencv2/core.hpp>

#include <array>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita::vision {

inline constexpr int kLandmarkCount = 68;
using Landmarks = std::array<cv::Point2d, kLandmarkCount>;  // iBUG order, frame pixels

// Where Debian's libdlib-data puts the 68-point model.
inline const char* kDefaultShapeModel = "/usr/share/dlib/shape_predictor_68_face_landmarks.dat";

class ModelFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class LandmarkPredictor {
 public:
  // Reads a dlib shape predictor file; throws ModelFileError naming the file when it is
  // missing, unreadable or not a 68-point model.
  explicit LandmarkPredictor(const std::filesystem::path& model_file);
  ~LandmarkPredictor();
  LandmarkPredictor(LandmarkPredictor&&) noexcept;
  LandmarkPredictor& operator=(LandmarkPredictor&&) noexcept;

  // The 68 points of the face in `box` (frame pixels) of an 8-bit gray image. The predictor
  // was trained on dlib's HOG detector boxes, so those fit best: give other detectors' boxes
  // through their BoxCalibration (below).
  Landmarks predict(const cv::Mat& gray, const cv::Rect2d& box) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The shape predictor starts from its mean shape laid into the box, so a box drawn
// differently from the HOG detector's (face-api's networks box the ears, hair and chin too)
// starts it from the wrong place and size. A calibration moves and scales a detector's box to
// the HOG box of the same face: centre + (offset_x * width, offset_y * height), size
// (scale_x * width, scale_y * height).
struct BoxCalibration {
  double offset_x = 0, offset_y = 0;
  double scale_x = 1, scale_y = 1;

  cv::Rect2d apply(const cv::Rect2d& box) const;
};

// The calibration of each detector.face backend, fitted with fit_box_calibration on the HOG
// faces of face-api's demo photos (plugins/detector/face_landmarks/README.md gives the figures
// and tests/vision/test_landmark_boxes.cpp checks them on other photos); hog: none.
BoxCalibration landmark_box_calibration(DetectorBackend backend);
// By a face box's `detector` name: a known backend's calibration, none for "" (a box that
// does not say where it came from is taken as it is). Throws std::invalid_argument naming an
// unknown name.
BoxCalibration landmark_box_calibration(const std::string& detector);

// The calibration that takes each `detector` box to the `hog` box of the same face: the mean
// over the pairs of the centre shift over the size and of the size ratios. Throws
// std::invalid_argument when there are no pairs.
struct BoxPair {
  cv::Rect2d detector, hog;
};
BoxCalibration fit_box_calibration(const std::vector<BoxPair>& pairs);

// Mean distance of the 68 points from the reference's, over the reference's inter-ocular
// distance (outer eye corners, points 36 and 45: the 300-W normalisation).
double landmark_error(const Landmarks& points, const Landmarks& reference);

// Head rotation in radians, OpenFace's convention: R = Rx * Ry * Rz in camera axes (x right,
// y down, z away from the camera), a face looking straight into the camera at 0, 0, 0;
// Rx pitch, Ry yaw, Rz roll. Translation in the 3D model's units (about millimetres).
struct HeadPose {
  double rx = 0, ry = 0, rz = 0;
  cv::Vec3d translation;
  double reprojection_error_px = 0;  // RMS over the points used, in pixels
};

// solvePnP (iterative, Levenberg-Marquardt) of 14 landmarks against a generic 3D face, with a
// pinhole camera of focal length `focal_px` (0: the image width, a usual webcam guess) and
// the principal point at the image centre.
HeadPose estimate_head_pose(const Landmarks& points, cv::Size image_size, double focal_px = 0);

// The names detector.face_landmarks publishes, in order: x_0..x_67, y_0..y_67, pose_Rx,
// pose_Ry, pose_Rz (OpenFace's CSV names), then the values of one face in that order.
const std::vector<std::string>& landmark_feature_names();
std::vector<double> landmark_feature_values(const Landmarks& points, const HeadPose& pose);

}  // namespace vita::vision
