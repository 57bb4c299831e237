// dlib's 68-point shape predictor and the solvePnP head pose (vita_vision) on the demo
// photos' faces: the points fall on the face in the iBUG layout, and the pose follows the
// image when it is mirrored or turned.
#include "vision_test_support.hpp"

#include "vita_vision/face_detector.hpp"
#include "vita_vision/face_landmarks.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <optional>

using Catch::Matchers::Contains;
using vita::vision::Landmarks;

namespace {

const vita::vision::LandmarkPredictor& predictor() {
  static const vita::vision::LandmarkPredictor p(vita::vision::kDefaultShapeModel);
  return p;
}

struct Measured {
  cv::Rect2d box;
  Landmarks points;
  vita::vision::HeadPose pose;
};

// The face of a gray image whose box centre is nearest `near` (the best-scoring face when
// `near` is not given), measured.
Measured measure(const cv::Mat& gray, std::optional<cv::Point2d> near = std::nullopt) {
  vita::vision::HogFaceDetector detector;
  const auto found = detector.detect(gray);
  REQUIRE_FALSE(found.empty());
  std::size_t chosen = 0;
  if (near) {
    auto distance = [&](const vita::vision::Detection& d) {
      return cv::norm(cv::Point2d(d.box.x + d.box.width / 2, d.box.y + d.box.height / 2) - *near);
    };
    for (std::size_t i = 1; i < found.size(); ++i)
      if (distance(found[i]) < distance(found[chosen])) chosen = i;
    REQUIRE(distance(found[chosen]) < found[chosen].box.width / 2);
  }
  Measured m;
  m.box = found[chosen].box;
  m.points = predictor().predict(gray, m.box);
  m.pose = vita::vision::estimate_head_pose(m.points, gray.size());
  return m;
}

cv::Mat gray_photo(int n) {
  cv::Mat gray;
  cv::cvtColor(vision_test::read_photo(n), gray, cv::COLOR_BGR2GRAY);
  return gray;
}

double mean_y(const Landmarks& p, int from, int to) {
  double s = 0;
  for (int i = from; i < to; ++i) s += p[static_cast<std::size_t>(i)].y;
  return s / (to - from);
}

constexpr double kDeg = 3.14159265358979323846 / 180.0;

}  // namespace

TEST_CASE("68 landmarks fall on the face in the iBUG layout", "[vision][landmarks]") {
  vita::vision::HogFaceDetector detector;
  int faces = 0;
  for (int sample : {3, 5, 6}) {
    const cv::Mat gray = gray_photo(sample);
    for (const auto& d : detector.detect(gray)) {
      CAPTURE(sample, d.box.x, d.box.y);
      const auto p = predictor().predict(gray, d.box);
      ++faces;
      // Inside the box grown by a quarter on each side (the jaw line reaches past HOG boxes).
      const cv::Rect2d grown(d.box.x - d.box.width / 4, d.box.y - d.box.height / 4, d.box.width * 1.5,
                             d.box.height * 1.5);
      for (const auto& q : p) CHECK(grown.contains(q));
      // Brows above eyes above the nose tip above the mouth above the chin.
      CHECK(mean_y(p, 17, 27) < mean_y(p, 36, 48));
      CHECK(mean_y(p, 36, 48) < p[30].y);
      CHECK(p[30].y < mean_y(p, 48, 68));
      CHECK(mean_y(p, 48, 68) < p[8].y);
      // The subject's right eye (36-41) is on the image's left, the jaw runs left to right.
      CHECK(p[36].x < p[39].x);
      CHECK(p[39].x < p[42].x);
      CHECK(p[42].x < p[45].x);
      CHECK(p[0].x < p[8].x);
      CHECK(p[8].x < p[16].x);
      CHECK(p[48].x < p[54].x);
    }
  }
  CHECK(faces == 12);
}

TEST_CASE("head pose: mirrored faces turn the other way, turned images roll by the turn", "[vision][pose]") {
  for (int sample : {3, 6}) {
    CAPTURE(sample);
    const cv::Mat gray = gray_photo(sample);
    const auto straight = measure(gray);
    CAPTURE(straight.pose.rx, straight.pose.ry, straight.pose.rz);
    // Angles of a person facing a camera, and a fit that explains the points.
    CHECK(std::abs(straight.pose.ry) < 45 * kDeg);
    CHECK(std::abs(straight.pose.rx) < 45 * kDeg);
    CHECK(std::abs(straight.pose.rz) < 45 * kDeg);
    CHECK(straight.pose.translation[2] > 0);  // in front of the camera
    CHECK(straight.pose.reprojection_error_px < 0.08 * straight.box.width);

    SECTION("mirroring negates yaw and roll and keeps pitch") {
      cv::Mat mirrored;
      cv::flip(gray, mirrored, 1);
      const cv::Point2d nose = straight.points[30];
      const auto m = measure(mirrored, cv::Point2d(gray.cols - 1 - nose.x, nose.y));
      CAPTURE(m.pose.rx, m.pose.ry, m.pose.rz);
      CHECK(m.pose.ry == Approx(-straight.pose.ry).margin(4 * kDeg));
      CHECK(m.pose.rz == Approx(-straight.pose.rz).margin(4 * kDeg));
      CHECK(m.pose.rx == Approx(straight.pose.rx).margin(4 * kDeg));
    }
    SECTION("turning the image about the face by 15 degrees changes the roll by 15 degrees") {
      for (double turn : {15.0, -15.0}) {
        CAPTURE(turn);
        const cv::Point2f centre(static_cast<float>(straight.points[30].x), static_cast<float>(straight.points[30].y));
        // getRotationMatrix2D turns counter-clockwise on screen for a positive angle; with
        // y down that is a negative rotation about the camera's z axis.
        const cv::Mat r = cv::getRotationMatrix2D(centre, turn, 1.0);
        cv::Mat turned;
        cv::warpAffine(gray, turned, r, gray.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
        const auto t = measure(turned, straight.points[30]);
        const double eye_line =
            std::atan2(t.points[45].y - t.points[36].y, t.points[45].x - t.points[36].x) -
            std::atan2(straight.points[45].y - straight.points[36].y, straight.points[45].x - straight.points[36].x);
        CAPTURE(t.pose.rz, t.pose.rx, t.pose.ry, eye_line);
        CHECK(t.pose.rz - straight.pose.rz == Approx(-turn * kDeg).margin(4 * kDeg));
      }
    }
  }
}

TEST_CASE("the landmark feature names are OpenFace's CSV names", "[vision][landmarks]") {
  const auto& names = vita::vision::landmark_feature_names();
  REQUIRE(names.size() == 139);
  CHECK(names[0] == "x_0");
  CHECK(names[67] == "x_67");
  CHECK(names[68] == "y_0");
  CHECK(names[135] == "y_67");
  CHECK(names[136] == "pose_Rx");
  CHECK(names[137] == "pose_Ry");
  CHECK(names[138] == "pose_Rz");
  Landmarks p;
  for (int i = 0; i < 68; ++i) p[static_cast<std::size_t>(i)] = cv::Point2d(i, 100 + i);
  vita::vision::HeadPose pose;
  pose.rx = 0.1, pose.ry = 0.2, pose.rz = 0.3;
  const auto v = vita::vision::landmark_feature_values(p, pose);
  REQUIRE(v.size() == 139);
  CHECK(v[5] == 5);
  CHECK(v[68 + 5] == 105);
  CHECK(v[136] == 0.1);
  CHECK(v[137] == 0.2);
  CHECK(v[138] == 0.3);
}

TEST_CASE("a missing or wrong shape predictor file is named", "[vision][landmarks]") {
  CHECK_THROWS_WITH(vita::vision::LandmarkPredictor("/nonexistent/sp.dat"),
                    Contains("/nonexistent/sp.dat") && Contains("does not exist"));
  const auto not_a_model = std::filesystem::temp_directory_path() / "vita_not_a_shape_predictor.dat";
  {
    std::FILE* f = std::fopen(not_a_model.c_str(), "wb");
    REQUIRE(f);
    std::fputs("this is not a dlib model", f);
    std::fclose(f);
  }
  CHECK_THROWS_WITH(vita::vision::LandmarkPredictor(not_a_model),
                    Contains(not_a_model.string()) && Contains("not a dlib shape predictor"));
  std::filesystem::remove(not_a_model);
}
