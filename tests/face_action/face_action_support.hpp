// Shared by the face_action tests: 68 landmarks of real faces (dlib's shape predictor from
// libdlib-data on face boxes in face-api's demo photos), landmark feature vectors in the
// contract detector.face_landmarks publishes (OpenFace names x_i, y_i, pose_R*), and OpenFace
// FeatureExtraction CSV files written in its 714-column layout.
#pragma once

#include "vita_face_action/action_units.hpp"

#include <vita/messages.hpp>

#include <dlib/image_processing.h>
#include <dlib/opencv/cv_image.h>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace face_action_test {

namespace fs = std::filesystem;
using vita::face_action::Landmarks;

// A face box in demo/sample<N>.jpg (the boxes tests/face uses).
struct FaceBox {
  int sample, x, y, width, height;
};
inline const std::vector<FaceBox>& face_boxes() {
  static const std::vector<FaceBox> boxes = {
      {1, 1476, 199, 203, 241}, {1, 414, 355, 177, 240}, {1, 838, 421, 186, 228}, {2, 1447, 153, 194, 242},
      {2, 902, 220, 151, 233},  {3, 585, 329, 199, 271}, {4, 664, 53, 187, 258},  {5, 1113, 198, 158, 236},
  };
  return boxes;
}

inline fs::path demo_photo(int sample) {
  return fs::path(VITA_FACE_API_DIR) / "demo" / ("sample" + std::to_string(sample) + ".jpg");
}

inline dlib::shape_predictor& shape_predictor() {
  static dlib::shape_predictor sp = [] {
    dlib::shape_predictor p;
    const fs::path file = VITA_DLIB_SHAPE_PREDICTOR;
    if (!fs::is_regular_file(file)) throw std::runtime_error(file.string() + " is missing (Debian: libdlib-data)");
    dlib::deserialize(file.string()) >> p;
    return p;
  }();
  return sp;
}

// dlib's 68 points for a face box, rounded to 0.1 px as OpenFace's CSV writes them, so that a
// CSV and a feature vector made from them hold the same numbers.
inline Landmarks landmarks_of(const cv::Mat& bgr, int x, int y, int width, int height) {
  const dlib::cv_image<dlib::bgr_pixel> image(cvIplImage(bgr));
  const auto shape = shape_predictor()(image, dlib::rectangle(x, y, x + width - 1, y + height - 1));
  if (shape.num_parts() != 68)
    throw std::runtime_error("shape predictor gave " + std::to_string(shape.num_parts()) + " points");
  Landmarks l;
  for (std::size_t i = 0; i < 68; ++i)
    l[i] = {std::round(shape.part(static_cast<unsigned long>(i)).x() * 10.0) / 10.0,
            std::round(shape.part(static_cast<unsigned long>(i)).y() * 10.0) / 10.0};
  return l;
}

inline Landmarks landmarks_of(const FaceBox& b) {
  static std::map<int, cv::Mat> photos;
  auto& photo = photos[b.sample];
  if (photo.empty()) photo = cv::imread(demo_photo(b.sample).string(), cv::IMREAD_COLOR);
  if (photo.empty())
    throw std::runtime_error(demo_photo(b.sample).string() +
                             ": cannot read (npm ci in plugins/detector/face_expression)");
  return landmarks_of(photo, b.x, b.y, b.width, b.height);
}

// The landmark message of detector.face_landmarks: x_0..x_67, y_0..y_67, pose_Rx/Ry/Rz, and
// (for replays with a clock of their own) a timestamp in seconds.
inline vita::msg::FeatureVector landmark_features(const Landmarks& l, double timestamp, bool with_timestamp = true) {
  vita::msg::FeatureVector v;
  for (int i = 0; i < 68; ++i) v.names.push_back("x_" + std::to_string(i));
  for (int i = 0; i < 68; ++i) v.names.push_back("y_" + std::to_string(i));
  v.names.insert(v.names.end(), {"pose_Rx", "pose_Ry", "pose_Rz"});
  if (with_timestamp) v.names.push_back("timestamp");
  v.values.resize(static_cast<Eigen::Index>(v.names.size()));
  for (int i = 0; i < 68; ++i) {
    v.values[i] = l[static_cast<std::size_t>(i)].x;
    v.values[68 + i] = l[static_cast<std::size_t>(i)].y;
  }
  v.values[136] = v.values[137] = v.values[138] = 0.0;
  if (with_timestamp) v.values[139] = timestamp;
  return v;
}

struct CsvRow {
  double timestamp;
  bool success;
  Landmarks landmarks;
  vita::face_action::ActionFeatures aus;
};

// An OpenFace 2.2 FeatureExtraction CSV with all 714 columns in its order (formats.md 2.1);
// `sep` is "," (current source) or ", " (older builds and the Windows binaries).
inline std::string openface_csv(const std::vector<CsvRow>& rows, const std::string& sep) {
  std::vector<std::string> names = {"frame", "face_id", "timestamp", "confidence", "success"};
  for (const char* g :
       {"gaze_0_x", "gaze_0_y", "gaze_0_z", "gaze_1_x", "gaze_1_y", "gaze_1_z", "gaze_angle_x", "gaze_angle_y"})
    names.push_back(g);
  for (const char* c : {"x", "y", "X", "Y", "Z"})
    for (int i = 0; i < 56; ++i) names.push_back(std::string("eye_lmk_") + c + "_" + std::to_string(i));
  for (const char* p : {"pose_Tx", "pose_Ty", "pose_Tz", "pose_Rx", "pose_Ry", "pose_Rz"}) names.push_back(p);
  for (const char* c : {"x", "y", "X", "Y", "Z"})
    for (int i = 0; i < 68; ++i) names.push_back(std::string(c) + "_" + std::to_string(i));
  for (const char* p : {"p_scale", "p_rx", "p_ry", "p_rz", "p_tx", "p_ty"}) names.push_back(p);
  for (int i = 0; i < 34; ++i) names.push_back("p_" + std::to_string(i));
  for (const auto& n : vita::face_action::feature_names()) names.push_back(n);
  if (names.size() != 714)
    throw std::logic_error("the OpenFace layout has 714 columns, made " + std::to_string(names.size()));

  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) out += (i ? sep : "") + names[i];
  out += "\n";
  char buf[64];
  auto fixed = [&](double v, int decimals) {
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    return std::string(buf);
  };
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const auto& row = rows[r];
    std::vector<std::string> cells = {std::to_string(r + 1), "0", fixed(row.timestamp, 3), "0.98",
                                      row.success ? "1" : "0"};
    for (int i = 0; i < 8; ++i) cells.push_back(fixed(0.1, 6));
    for (int i = 0; i < 5 * 56; ++i) cells.push_back(fixed(1.5, 1));
    for (int i = 0; i < 6; ++i) cells.push_back(fixed(0.0, i < 3 ? 1 : 3));
    for (int i = 0; i < 68; ++i) cells.push_back(fixed(row.landmarks[static_cast<std::size_t>(i)].x, 1));
    for (int i = 0; i < 68; ++i) cells.push_back(fixed(row.landmarks[static_cast<std::size_t>(i)].y, 1));
    for (int i = 0; i < 3 * 68; ++i) cells.push_back(fixed(10.0, 1));
    for (int i = 0; i < 40; ++i) cells.push_back(fixed(0.0, 3));
    for (double a : row.aus) cells.push_back(fixed(a, 2));
    for (std::size_t i = 0; i < cells.size(); ++i) out += (i ? sep : "") + cells[i];
    out += "\n";
  }
  return out;
}

}  // namespace face_action_test
