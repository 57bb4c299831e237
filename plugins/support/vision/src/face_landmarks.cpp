#include "vita_vision/face_landmarks.hpp"

#include <dlib/image_processing/shape_predictor.h>
#include <dlib/opencv/cv_image.h>
#include <dlib/serialize.h>

#include <opencv2/calib3d.hpp>

#include <cmath>
#include <fstream>

namespace vita::vision {

namespace fs = std::filesystem;

struct LandmarkPredictor::Impl {
  dlib::shape_predictor predictor;
};

LandmarkPredictor::LandmarkPredictor(const fs::path& model_file) : impl_(std::make_unique<Impl>()) {
  std::error_code ec;
  if (!fs::is_regular_file(model_file, ec))
    throw ModelFileError("shape predictor " + model_file.string() +
                         " does not exist (Debian: apt-get install libdlib-data)");
  std::ifstream in(model_file, std::ios::binary);
  if (!in) throw ModelFileError("shape predictor " + model_file.string() + " cannot be read");
  try {
    dlib::deserialize(impl_->predictor, in);
  } catch (const std::exception& e) {
    throw ModelFileError("shape predictor " + model_file.string() + " is not a dlib shape predictor: " + e.what());
  }
  if (impl_->predictor.num_parts() != kLandmarkCount)
    throw ModelFileError("shape predictor " + model_file.string() + " has " +
                         std::to_string(impl_->predictor.num_parts()) + " points, not 68");
}
LandmarkPredictor::~LandmarkPredictor() = default;
LandmarkPredictor::LandmarkPredictor(LandmarkPredictor&&) noexcept = default;
LandmarkPredictor& LandmarkPredictor::operator=(LandmarkPredictor&&) noexcept = default;

Landmarks LandmarkPredictor::predict(const cv::Mat& gray, const cv::Rect2d& box) const {
  if (gray.type() != CV_8UC1) throw std::invalid_argument("LandmarkPredictor: the image must be 8-bit gray");
  dlib::cv_image<unsigned char> image(*const_cast<cv::Mat*>(&gray));  // read only
  const dlib::rectangle rect(std::lround(box.x), std::lround(box.y), std::lround(box.x + box.width) - 1,
                             std::lround(box.y + box.height) - 1);
  const dlib::full_object_detection shape = impl_->predictor(image, rect);
  Landmarks points;
  for (int i = 0; i < kLandmarkCount; ++i) {
    const auto p = shape.part(static_cast<unsigned long>(i));
    points[static_cast<std::size_t>(i)] = cv::Point2d(static_cast<double>(p.x()), static_cast<double>(p.y()));
  }
  return points;
}

cv::Rect2d BoxCalibration::apply(const cv::Rect2d& box) const {
  const double w = scale_x * box.width, h = scale_y * box.height;
  const double cx = box.x + box.width * (0.5 + offset_x), cy = box.y + box.height * (0.5 + offset_y);
  return {cx - w / 2, cy - h / 2, w, h};
}

BoxCalibration landmark_box_calibration(DetectorBackend backend) {
  switch (backend) {
    case DetectorBackend::hog: return {};
    // Fitted on the 19 faces HOG finds in face-api's demo photos (detector.face's defaults for
    // each network): the tiny detector's box is about 1.3 times HOG's in width and 1.2 in
    // height, its centre 5% of its height lower; the SSD's is narrower (0.85) and taller (1.2)
    // than HOG's, its centre 9% of its height higher.
    case DetectorBackend::ssd_mobilenet: return {-0.029, 0.089, 1.183, 0.818};
    case DetectorBackend::tiny_face: return {-0.012, -0.048, 0.783, 0.843};
  }
  return {};
}

BoxCalibration landmark_box_calibration(const std::string& detector) {
  if (detector.empty()) return {};
  try {
    return landmark_box_calibration(parse_detector_backend(detector));
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("face box from an unknown detector: ") + e.what());
  }
}

BoxCalibration fit_box_calibration(const std::vector<BoxPair>& pairs) {
  if (pairs.empty()) throw std::invalid_argument("fit_box_calibration: no box pairs to fit on");
  BoxCalibration c{0, 0, 0, 0};
  for (const auto& [d, h] : pairs) {
    c.offset_x += (h.x + h.width / 2 - d.x - d.width / 2) / d.width;
    c.offset_y += (h.y + h.height / 2 - d.y - d.height / 2) / d.height;
    c.scale_x += h.width / d.width;
    c.scale_y += h.height / d.height;
  }
  const double n = static_cast<double>(pairs.size());
  c.offset_x /= n;
  c.offset_y /= n;
  c.scale_x /= n;
  c.scale_y /= n;
  return c;
}

double landmark_error(const Landmarks& points, const Landmarks& reference) {
  double sum = 0;
  for (std::size_t i = 0; i < points.size(); ++i) sum += cv::norm(points[i] - reference[i]);
  const double inter_ocular = cv::norm(reference[36] - reference[45]);
  return sum / static_cast<double>(points.size()) / inter_ocular;
}

namespace {

// A generic adult face in millimetres, camera-style axes (x towards the image right, y down,
// z away from the camera), origin at the nose tip: the usual anthropometric averages for the
// points that move least with expression (eye corners, nose, outer brows, jaw sides, chin)
// plus the mouth corners, which anchor the lower face.
struct ModelPoint {
  int index;
  cv::Point3d position;
};
const std::array<ModelPoint, 14> kFaceModel = {{
    {30, {0.0, 0.0, 0.0}},       // nose tip
    {27, {0.0, -48.0, 22.0}},    // nose bridge, between the eyes
    {33, {0.0, 12.0, 14.0}},     // below the nose tip
    {8, {0.0, 70.0, 30.0}},      // chin
    {36, {-45.0, -35.0, 35.0}},  // right eye outer corner (image left)
    {39, {-15.0, -34.0, 28.0}},  // right eye inner corner
    {42, {15.0, -34.0, 28.0}},   // left eye inner corner
    {45, {45.0, -35.0, 35.0}},   // left eye outer corner
    {17, {-60.0, -55.0, 45.0}},  // right brow outer end
    {26, {60.0, -55.0, 45.0}},   // left brow outer end
    {48, {-28.0, 30.0, 30.0}},   // right mouth corner
    {54, {28.0, 30.0, 30.0}},    // left mouth corner
    {2, {-68.0, 12.0, 95.0}},    // right jaw side
    {14, {68.0, 12.0, 95.0}},    // left jaw side
}};

}  // namespace

HeadPose estimate_head_pose(const Landmarks& points, cv::Size image_size, double focal_px) {
  std::vector<cv::Point3d> model;
  std::vector<cv::Point2d> image;
  for (const auto& m : kFaceModel) {
    model.push_back(m.position);
    image.push_back(points[static_cast<std::size_t>(m.index)]);
  }
  const double f = focal_px > 0 ? focal_px : static_cast<double>(image_size.width);
  const cv::Matx33d camera(f, 0, image_size.width / 2.0, 0, f, image_size.height / 2.0, 0, 0, 1);
  // Start from a face straight ahead at the distance its eye span suggests, so the iteration
  // does not settle behind the camera.
  const double eye_span = cv::norm(points[36] - points[45]);
  const double z0 = eye_span > 1 ? f * 90.0 / eye_span : 600.0;
  const cv::Point2d nose = points[30];
  cv::Mat rvec = cv::Mat::zeros(3, 1, CV_64F);
  cv::Mat tvec = (cv::Mat_<double>(3, 1) << (nose.x - camera(0, 2)) * z0 / f, (nose.y - camera(1, 2)) * z0 / f, z0);
  cv::solvePnP(model, image, camera, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);

  cv::Matx33d r;
  cv::Rodrigues(rvec, r);
  HeadPose pose;
  // R = Rx(a) Ry(b) Rz(c): R(0,2) = sin b, R(1,2) = -sin a cos b, R(2,2) = cos a cos b,
  // R(0,1) = -cos b sin c, R(0,0) = cos b cos c.
  pose.ry = std::asin(std::clamp(r(0, 2), -1.0, 1.0));
  pose.rx = std::atan2(-r(1, 2), r(2, 2));
  pose.rz = std::atan2(-r(0, 1), r(0, 0));
  pose.translation = cv::Vec3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));

  std::vector<cv::Point2d> projected;
  cv::projectPoints(model, rvec, tvec, camera, cv::noArray(), projected);
  double sum = 0;
  for (std::size_t i = 0; i < projected.size(); ++i) {
    const cv::Point2d d = projected[i] - image[i];
    sum += d.dot(d);
  }
  pose.reprojection_error_px = std::sqrt(sum / static_cast<double>(projected.size()));
  return pose;
}

const std::vector<std::string>& landmark_feature_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const char* axis : {"x_", "y_"})
      for (int i = 0; i < kLandmarkCount; ++i) n.push_back(axis + std::to_string(i));
    n.insert(n.end(), {"pose_Rx", "pose_Ry", "pose_Rz"});
    return n;
  }();
  return names;
}

std::vector<double> landmark_feature_values(const Landmarks& points, const HeadPose& pose) {
  std::vector<double> v;
  v.reserve(2 * kLandmarkCount + 3);
  for (const auto& p : points) v.push_back(p.x);
  for (const auto& p : points) v.push_back(p.y);
  v.insert(v.end(), {pose.rx, pose.ry, pose.rz});
  return v;
}

}  // namespace vita::vision
