// dlib's HOG face detector (vita::vision::HogFaceDetector), the SSD MobileNet v1 and the tiny
// face detector backends (vita::vision::FaceDetector) on face-api's demo photos against faces marked by hand, and the
// coachee tracker on made-up detections.
#include "vision_test_support.hpp"

#include "vita_vision/face_detector.hpp"
#include "vita_vision/mat_frame.hpp"

#include <algorithm>
#include <cstdio>
#include <functional>
#include <map>

#include <catch2/catch.hpp>

#include <cmath>

using vita::vision::CoacheeTracker;
using vita::vision::Detection;

namespace {

cv::Mat gray_photo(int n) {
  cv::Mat gray;
  cv::cvtColor(vision_test::read_photo(n), gray, cv::COLOR_BGR2GRAY);
  return gray;
}

double centre_distance(const cv::Rect2d& box, const vision_test::MarkedFace& face) {
  return std::hypot(box.x + box.width / 2 - face.cx, box.y + box.height / 2 - face.cy);
}

// The marked face of `photo` whose centre is nearest the box's.
std::size_t nearest_face(const cv::Rect2d& box, const vision_test::MarkedPhoto& photo) {
  std::size_t nearest = 0;
  for (std::size_t i = 1; i < photo.faces.size(); ++i)
    if (centre_distance(box, photo.faces[i]) < centre_distance(box, photo.faces[nearest])) nearest = i;
  return nearest;
}

// Checks that every box is on a marked face (not the background, clothes, a badge), with a
// confidence in (0.5, 1) and a face's width (the faces here are 180 to 260 px wide); returns
// how many boxes each marked face got.
std::vector<int> boxes_on_faces(const std::vector<Detection>& found, const vision_test::MarkedPhoto& photo) {
  std::vector<int> hits(photo.faces.size(), 0);
  for (const auto& d : found) {
    CAPTURE(d.box.x, d.box.y, d.box.width, d.box.height, d.score);
    const std::size_t nearest = nearest_face(d.box, photo);
    CHECK(centre_distance(d.box, photo.faces[nearest]) < vision_test::kOnFacePixels);
    ++hits[nearest];
    CHECK(d.confidence > 0.5);
    CHECK(d.confidence < 1.0);
    CHECK(d.box.width > 100);
  }
  return hits;
}

// Runs `detector` on each marked demo photo: `expected` faces each, every box on a marked
// face (checked by `check_box` too), every marked face found exactly once, the best first.
// The number of faces found in all.
std::size_t count_each_face_found_once(vita::vision::FaceDetector& detector, const std::map<int, std::size_t>& expected,
                                       const std::function<void(const Detection&)>& check_box) {
  std::size_t found_total = 0;
  for (const auto& photo : vision_test::marked_photos()) {
    CAPTURE(photo.sample);
    const cv::Mat image = vision_test::read_photo(photo.sample);
    const auto found = detector.detect(vita::vision::frame_of(image, vita::msg::PixelFormat::bgr8));
    CHECK(found.size() == expected.at(photo.sample));
    std::vector<int> hits(photo.faces.size(), 0);
    for (const auto& d : found) {
      CAPTURE(d.box.x, d.box.y, d.box.width, d.box.height, d.score);
      const std::size_t nearest = nearest_face(d.box, photo);
      CHECK(centre_distance(d.box, photo.faces[nearest]) < vision_test::kOnFacePixels);
      ++hits[nearest];
      check_box(d);
    }
    for (std::size_t i = 0; i < photo.faces.size(); ++i) {
      CAPTURE(photo.faces[i].what);
      CHECK(hits[i] == 1);
    }
    for (std::size_t i = 1; i < found.size(); ++i) CHECK(found[i - 1].score >= found[i].score);
    found_total += found.size();
  }
  return found_total;
}

Detection at(double x, double y, double side) {
  Detection d;
  d.box = cv::Rect2d(x, y, side, side);
  d.score = 1.0;
  d.confidence = vita::vision::squash_score(1.0);
  return d;
}

}  // namespace

TEST_CASE("the HOG detector finds the frontal faces of the demo photos and no background", "[vision][detector]") {
  vita::vision::HogFaceDetector detector;  // the defaults detector.face uses
  std::size_t visible = 0, found_visible = 0;
  for (const auto& photo : vision_test::marked_photos()) {
    CAPTURE(photo.sample);
    const auto found = detector.detect(gray_photo(photo.sample));
    // No box off a marked face, and at most one per face.
    const auto hits = boxes_on_faces(found, photo);
    for (std::size_t i = 0; i < photo.faces.size(); ++i) {
      CAPTURE(photo.faces[i].what);
      CHECK(hits[i] <= 1);
      // Every frontal face is found; the turned ones are the frontal detector's known limit.
      if (photo.faces[i].frontal) CHECK(hits[i] == 1);
      visible += 1;
      found_visible += hits[i] > 0 ? 1 : 0;
    }
    // Best score first.
    for (std::size_t i = 1; i < found.size(); ++i) CHECK(found[i - 1].score >= found[i].score);
  }
  // 22 visible faces; the HOG frontal detector finds the 19 frontal ones and none of the
  // three turned ones (sample2 middle and left, sample4 left).
  CHECK(visible == 22);
  CHECK(found_visible == 19);
}

TEST_CASE("dlib's own threshold 0 boxes a badge in sample1, which detector.face's 0.2 drops", "[vision][detector]") {
  vita::vision::DetectorOptions zero;
  zero.threshold = 0.0;
  vita::vision::HogFaceDetector detector(zero);
  const auto found = detector.detect(gray_photo(1));
  REQUIRE(found.size() == 4);
  // The weakest box is the round badge on the right-hand woman's shirt, far from any face.
  const auto& badge = found.back();
  for (const auto& face : vision_test::marked_photos()[0].faces) CHECK(centre_distance(badge.box, face) > 150);
  CHECK(badge.score < 0.2);
  CHECK(vita::vision::HogFaceDetector().detect(gray_photo(1)).size() == 3);
}

TEST_CASE("detection in a region and on a scaled-down frame returns boxes in frame pixels", "[vision][detector]") {
  const cv::Mat gray = gray_photo(3);
  vita::vision::HogFaceDetector full;
  const auto all = full.detect(gray);
  REQUIRE(all.size() == 3);

  SECTION("a region around one face finds that face at the same place") {
    const cv::Rect2d face = all[0].box;
    const cv::Rect region(static_cast<int>(face.x - face.width), static_cast<int>(face.y - face.height),
                          static_cast<int>(3 * face.width), static_cast<int>(3 * face.height));
    const auto local = full.detect_in(gray, region);
    REQUIRE(local.size() == 1);
    // The region's own pyramid lands the scan windows on a slightly different grid.
    CHECK(vita::vision::iou(local[0].box, face) > 0.8);
  }
  SECTION("max_width scales the scan, not the boxes") {
    vita::vision::DetectorOptions o;
    o.max_width = 960;
    vita::vision::HogFaceDetector half(o);
    const auto scaled = half.detect(gray);
    REQUIRE(scaled.size() == 3);
    for (const auto& s : scaled) {
      double best = 0;
      for (const auto& a : all) best = std::max(best, vita::vision::iou(s.box, a.box));
      CHECK(best > 0.5);
    }
  }
  SECTION("a colour image is refused") {
    CHECK_THROWS_AS(full.detect(vision_test::read_photo(3)), std::invalid_argument);
  }
}

TEST_CASE("the tracker chooses the largest, most central face and keeps it", "[vision][tracker]") {
  const cv::Size frame(640, 480);
  CoacheeTracker tracker;
  CHECK_FALSE(tracker.update({}, frame));
  CHECK(tracker.track_id() == 0);

  // A large face at the edge against a slightly smaller one in the centre: centrality wins;
  // a much larger face at the edge wins over a small central one.
  const Detection edge = at(0, 0, 150), centre = at(260, 180, 120), small_centre = at(300, 220, 40);
  CHECK(*tracker.update({edge, centre}, frame) == 1);
  CHECK(tracker.track_id() == 1);
  CoacheeTracker other;
  CHECK(*other.update({small_centre, edge}, frame) == 1);

  SECTION("it follows its face as it moves, while another face grows larger") {
    for (int step = 1; step <= 10; ++step) {
      const Detection moved = at(260 + 8 * step, 180, 120);
      const Detection grown = at(20, 20, 120 + 10 * step);
      const auto chosen = tracker.update({grown, moved}, frame);
      REQUIRE(chosen);
      CHECK(*chosen == 1);
    }
    CHECK(tracker.track_id() == 1);
  }
  SECTION("missing for max_missed frames keeps the track, one more gives it up") {
    for (int i = 0; i < 15; ++i) CHECK_FALSE(tracker.update({edge}, frame));  // only the other face
    CHECK(tracker.tracking());
    CHECK(tracker.missed() == 15);
    CHECK(*tracker.update({edge}, frame) == 0);  // the 16th frame: a new choice
    CHECK(tracker.track_id() == 2);
    CHECK(tracker.missed() == 0);
  }
  SECTION("the face coming back within max_missed continues the same track") {
    for (int i = 0; i < 5; ++i) CHECK_FALSE(tracker.update({}, frame));
    CHECK(*tracker.update({edge, centre}, frame) == 1);
    CHECK(tracker.track_id() == 1);
  }
}

TEST_CASE("iou and the confidence squash", "[vision][tracker]") {
  CHECK(vita::vision::iou({0, 0, 10, 10}, {0, 0, 10, 10}) == Approx(1.0));
  CHECK(vita::vision::iou({0, 0, 10, 10}, {5, 0, 10, 10}) == Approx(50.0 / 150.0));
  CHECK(vita::vision::iou({0, 0, 10, 10}, {20, 20, 5, 5}) == 0.0);
  CHECK(vita::vision::squash_score(0.0) == Approx(0.5));
  CHECK(vita::vision::squash_score(1.0) == Approx(1.0 / (1.0 + std::exp(-2.0))));
  CHECK(vita::vision::squash_score(-1.0) < 0.5);
}

TEST_CASE("the SSD backend finds every visible face of the demo photos, turned ones too, and no background",
          "[vision][detector][ssd]") {
  vita::vision::DetectorOptions options;  // detector.face's defaults (min_confidence 0.5, max_results 100)
  options.backend = vita::vision::DetectorBackend::ssd_mobilenet;
  options.ssd_model_dir = std::filesystem::path(VITA_FACE_API_DIR) / "model";
  vita::vision::FaceDetector detector(options);
  // Every visible face of each photo (vision_test::marked_photos: 3, 3, 3, 4, 5, 4), found
  // once each: sample2's bowed middle face and profile on the left, and sample4's face turned
  // away over her shoulder, which the HOG detector misses, included.
  const std::map<int, std::size_t> expected = {{1, 3}, {2, 3}, {3, 3}, {4, 4}, {5, 5}, {6, 4}};
  const std::size_t found_total = count_each_face_found_once(detector, expected, [](const Detection& d) {
    CHECK(d.confidence > 0.5);
    CHECK(d.confidence < 1.0);
    CHECK(d.box.width > 100);
    CHECK(d.confidence == d.score);
    CHECK(d.box.width < 300);
  });
  CHECK(found_total == 22);
}

TEST_CASE("the SSD backend: a region returns frame pixels, limits apply, a bad model is named",
          "[vision][detector][ssd]") {
  vita::vision::DetectorOptions options;
  options.backend = vita::vision::DetectorBackend::ssd_mobilenet;
  options.ssd_model_dir = std::filesystem::path(VITA_FACE_API_DIR) / "model";
  const cv::Mat image = vision_test::read_photo(3);
  const auto frame = vita::vision::frame_of(image, vita::msg::PixelFormat::bgr8);

  SECTION("a region around one face finds it at the same place") {
    vita::vision::FaceDetector detector(options);
    const auto all = detector.detect(frame);
    REQUIRE(all.size() == 3);
    const cv::Rect2d face = all[0].box;
    const cv::Rect region(static_cast<int>(face.x - face.width / 2), static_cast<int>(face.y - face.height / 2),
                          static_cast<int>(2 * face.width), static_cast<int>(2 * face.height));
    const auto local = detector.detect_in(frame, region);
    REQUIRE(local.size() == 1);
    CHECK(vita::vision::iou(local[0].box, face) > 0.7);
    CHECK((local[0].box & cv::Rect2d(region)).area() == Approx(local[0].box.area()));
  }
  SECTION("max_results keeps the best, a higher min_confidence drops the weaker faces") {
    options.max_results = 2;
    vita::vision::FaceDetector two(options);
    const auto best = two.detect(frame);
    REQUIRE(best.size() == 2);
    options.max_results = 100;
    options.min_confidence = 0.9;
    vita::vision::FaceDetector strict(options);
    for (const auto& d : strict.detect(frame)) CHECK(d.confidence >= 0.9);
    CHECK(strict.detect(frame).size() < 3);  // sample3's middle face scores about 0.62
  }
  SECTION("min_confidence 0 is refused for the SSD, a missing model names its file") {
    options.min_confidence = 0;
    CHECK_THROWS_AS(vita::vision::FaceDetector(options), std::invalid_argument);
    options.min_confidence = 0.5;
    options.ssd_model_dir = "/nonexistent/face-api";
    CHECK_THROWS_WITH(vita::vision::FaceDetector(options),
                      Catch::Matchers::Contains("/nonexistent/face-api/ssd_mobilenetv1_model-weights_manifest.json"));
  }
  SECTION("the backend names") {
    CHECK(vita::vision::parse_detector_backend("hog") == vita::vision::DetectorBackend::hog);
    CHECK(vita::vision::parse_detector_backend("ssd_mobilenet") == vita::vision::DetectorBackend::ssd_mobilenet);
    CHECK_THROWS_WITH(vita::vision::parse_detector_backend("yolo"), Catch::Matchers::Contains("\"yolo\""));
  }
}

namespace {

vita::vision::DetectorOptions tiny_options() {
  vita::vision::DetectorOptions options;  // detector.face's defaults: input 512, region 160, score 0.3
  options.backend = vita::vision::DetectorBackend::tiny_face;
  options.tiny_model_dir = std::filesystem::path(VITA_FACE_API_DIR) / "model";
  return options;
}

}  // namespace

TEST_CASE("the tiny face backend finds every visible face of the demo photos, turned ones too, and no background",
          "[vision][detector][tiny]") {
  vita::vision::FaceDetector detector(tiny_options());
  // The same counts as the SSD's (vision_test::marked_photos: 3, 3, 3, 4, 5, 4), found once
  // each, sample2's bowed middle face and profile and sample4's face turned away included. Its
  // boxes are wider than the SSD's (about 1.5x) and reach lower, below the chin: 200 to 310 px.
  const std::map<int, std::size_t> expected = {{1, 3}, {2, 3}, {3, 3}, {4, 4}, {5, 5}, {6, 4}};
  const std::size_t found_total = count_each_face_found_once(detector, expected, [](const Detection& d) {
    CHECK(d.confidence == d.score);
    CHECK(d.score > 0.3);
    CHECK(d.box.width > 150);
    CHECK(d.box.width < 350);
  });
  CHECK(found_total == 22);
}

TEST_CASE("the tiny face backend: tracked regions at 160 find their face, bad settings are named",
          "[vision][detector][tiny]") {
  SECTION("each face's tracked region (its box grown by half on every side) finds it again") {
    vita::vision::FaceDetector detector(tiny_options());
    std::size_t regions = 0;
    for (const auto& photo : vision_test::marked_photos()) {
      CAPTURE(photo.sample);
      const cv::Mat image = vision_test::read_photo(photo.sample);
      const auto frame = vita::vision::frame_of(image, vita::msg::PixelFormat::bgr8);
      for (const auto& face : detector.detect(frame)) {
        const cv::Rect2d& b = face.box;
        const cv::Rect region(cv::Rect2d(b.x - b.width / 2, b.y - b.height / 2, 2 * b.width, 2 * b.height));
        const auto local = detector.detect_around(frame, region);
        CAPTURE(b.x, b.y, b.width, b.height);
        REQUIRE(!local.empty());
        // The tracker continues the track with IoU >= 0.3; the best region box is well above.
        CHECK(vita::vision::iou(local[0].box, b) > 0.5);
        CHECK((local[0].box & cv::Rect2d(region)).area() == Approx(local[0].box.area()));
        ++regions;
      }
    }
    CHECK(regions == 22);
  }
  SECTION("input sizes must be multiples of 32, the threshold in (0, 1), the model is named") {
    auto options = tiny_options();
    options.tiny_input_size = 500;
    CHECK_THROWS_WITH(vita::vision::FaceDetector(options),
                      Catch::Matchers::Contains("tiny_input_size") && Catch::Matchers::Contains("500"));
    options = tiny_options();
    options.tiny_region_input_size = 0;
    CHECK_THROWS_WITH(vita::vision::FaceDetector(options), Catch::Matchers::Contains("tiny_region_input_size"));
    options = tiny_options();
    options.tiny_score_threshold = 1.0;
    CHECK_THROWS_WITH(vita::vision::FaceDetector(options), Catch::Matchers::Contains("tiny_score_threshold"));
    options = tiny_options();
    options.tiny_model_dir = "/nonexistent/face-api";
    CHECK_THROWS_WITH(
        vita::vision::FaceDetector(options),
        Catch::Matchers::Contains("/nonexistent/face-api/tiny_face_detector_model-weights_manifest.json"));
    CHECK(vita::vision::parse_detector_backend("tiny_face") == vita::vision::DetectorBackend::tiny_face);
    CHECK(std::string(vita::vision::detector_backend_name(vita::vision::DetectorBackend::tiny_face)) == "tiny_face");
  }
}

namespace {

// A 640x480 frame of `photo` with the point `centre` at its centre, scaled by `scale`: a face
// close to a laptop camera.
cv::Mat camera_view(const cv::Mat& photo, cv::Point2d centre, double scale) {
  const cv::Mat warp = (cv::Mat_<double>(2, 3) << scale, 0, 320 - scale * centre.x, 0, scale, 240 - scale * centre.y);
  cv::Mat frame;
  cv::warpAffine(photo, frame, warp, cv::Size(640, 480), scale < 1 ? cv::INTER_AREA : cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  return frame;
}

// Whether a box of `found` has its centre within `within` px of the frame centre.
bool centre_face_found(const std::vector<Detection>& found, double within) {
  return std::any_of(found.begin(), found.end(), [&](const Detection& d) {
    return std::hypot(d.box.x + d.box.width / 2 - 320, d.box.y + d.box.height / 2 - 240) < within;
  });
}

}  // namespace

TEST_CASE("the tiny face backend's second scan at 160 finds faces close to the camera that 512 alone misses",
          "[vision][detector][tiny]") {
  auto close_scan = tiny_options();  // detector.face's defaults: input 512, close_input_size 160
  auto single = tiny_options();
  single.tiny_close_input_size = 0;
  vita::vision::FaceDetector with_close(close_scan), without(single);
  // Faces of face-api's demo photos and of dlib's example photos (Debian's libdlib19.1: the
  // faces dlib marked at 60 px or more in examples/faces/*.xml, which nothing here was tuned
  // on), each at the centre of a 640x480 frame, its HOG-sized box (dlib's marks; the SSD's box
  // x 1.18 on the demo photos, the calibration of vita::vision::landmark_box_calibration) 240,
  // 300 and 360 px wide: a coachee half a metre from a laptop camera, and closer.
  struct Source {
    cv::Mat photo;
    cv::Point2d centre;
    double width;
  };
  std::vector<Source> demo, dlib;
  {
    auto ssd = tiny_options();
    ssd.backend = vita::vision::DetectorBackend::ssd_mobilenet;
    ssd.ssd_model_dir = ssd.tiny_model_dir;
    vita::vision::FaceDetector widths(ssd);
    for (const auto& photo : vision_test::marked_photos()) {
      const cv::Mat image = vision_test::read_photo(photo.sample);
      const auto found = widths.detect(vita::vision::frame_of(image, vita::msg::PixelFormat::bgr8));
      for (const auto& face : photo.faces)
        for (const auto& d : found)
          if (centre_distance(d.box, face) < vision_test::kOnFacePixels)
            demo.push_back({image, {face.cx, face.cy}, 1.18 * d.box.width});
    }
  }
  REQUIRE(demo.size() == 22);
  struct Mark {
    const char* file;
    double left, top, width;
  };
  const Mark marks[] = {{"2008_001009.jpg", 145, 79, 76},  {"2008_001009.jpg", 125, 214, 90},
                        {"2008_001322.jpg", 104, 162, 76}, {"2008_001322.jpg", 232, 218, 63},
                        {"2008_001322.jpg", 344, 155, 90}, {"2008_002506.jpg", 329, 78, 109},
                        {"2008_002506.jpg", 224, 95, 91},  {"2008_002506.jpg", 125, 65, 90},
                        {"2009_004587.jpg", 154, 46, 75},  {"2009_004587.jpg", 266, 280, 63}};
  for (const auto& m : marks) {
    const auto file = std::filesystem::path("/usr/share/doc/libdlib19.1/examples/faces") / m.file;
    const cv::Mat image = cv::imread(file.string(), cv::IMREAD_COLOR);
    INFO(file.string() << ": Debian's libdlib19.1 (dlib's example photos)");
    REQUIRE_FALSE(image.empty());
    dlib.push_back({image, {m.left + m.width / 2, m.top + m.width / 2}, m.width});
  }
  for (const auto* set : {&demo, &dlib}) {
    for (const double width : {240.0, 300.0, 360.0}) {
      int found_with = 0, found_without = 0;
      for (const auto& source : *set) {
        const auto frame = vita::vision::frame_of(camera_view(source.photo, source.centre, width / source.width),
                                                  vita::msg::PixelFormat::bgr8);
        found_with += centre_face_found(with_close.detect(frame), width / 2) ? 1 : 0;
        found_without += centre_face_found(without.detect(frame), width / 2) ? 1 : 0;
      }
      std::printf("%s, faces %.0f px wide: %d of %zu found with the scan at 160, %d without\n",
                  set == &demo ? "demo photos" : "dlib's photos", width, found_with, set->size(), found_without);
      CAPTURE(width, found_with, found_without);
      // 512 alone loses a third to half of them; with the scan at 160 at most the three demo
      // faces turned furthest are missed at the largest size (22, 21, 19 of 22; 10 of 10).
      CHECK(found_with > found_without);
      CHECK(found_with + 3 >= static_cast<int>(set->size()));
    }
  }
}
