// dlib's 68 landmarks fitted from the boxes of face-api's detectors (tiny_face, ssd_mobilenet)
// against those fitted from dlib's HOG boxes, which the shape predictor was trained on: the
// box calibration (vita::vision::BoxCalibration) is fitted on face-api's demo photos and checked
// here on photos it was not fitted on (dlib's own example photos, Debian's libdlib19.1), against
// what HOG itself gives when the same photo is scaled a little; and detector.face_landmarks
// applying it by the detector a box names.
#include "vision_test_support.hpp"

#include "vita_vision/face_box.hpp"
#include "vita_vision/face_detector.hpp"
#include "vita_vision/face_landmarks.hpp"
#include "vita_vision/mat_frame.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/testing.hpp>
#include <vita_test/plugin_node.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <optional>

using Catch::Matchers::Contains;
using vita::vision::BoxCalibration;
using vita::vision::DetectorBackend;

TEST_CASE("a box calibration moves and scales a box about its centre, and fitting recovers it",
          "[vision][landmarks][calibration]") {
  const BoxCalibration c{0.05, -0.10, 0.8, 0.9};
  const cv::Rect2d box(100, 200, 50, 60);
  const cv::Rect2d moved = c.apply(box);
  CHECK(moved.width == Approx(40));
  CHECK(moved.height == Approx(54));
  CHECK(moved.x + moved.width / 2 == Approx(125 + 0.05 * 50));
  CHECK(moved.y + moved.height / 2 == Approx(230 - 0.10 * 60));
  CHECK(BoxCalibration{}.apply(box) == box);

  // Pairs drawn by a known calibration, at different places and sizes, are fitted back to it.
  std::vector<vita::vision::BoxPair> pairs;
  for (int i = 0; i < 5; ++i) {
    const cv::Rect2d d(10.0 * i, 300.0 - 20 * i, 40.0 + 30 * i, 50.0 + 25 * i);
    pairs.push_back({d, c.apply(d)});
  }
  const BoxCalibration fitted = vita::vision::fit_box_calibration(pairs);
  CHECK(fitted.offset_x == Approx(c.offset_x));
  CHECK(fitted.offset_y == Approx(c.offset_y));
  CHECK(fitted.scale_x == Approx(c.scale_x));
  CHECK(fitted.scale_y == Approx(c.scale_y));
  CHECK_THROWS_WITH(vita::vision::fit_box_calibration({}), Contains("no box pairs"));
}

TEST_CASE("each backend's calibration is found by the name a face box carries", "[vision][landmarks][calibration]") {
  auto same = [](const BoxCalibration& a, const BoxCalibration& b) {
    return a.offset_x == b.offset_x && a.offset_y == b.offset_y && a.scale_x == b.scale_x && a.scale_y == b.scale_y;
  };
  CHECK(same(vita::vision::landmark_box_calibration(DetectorBackend::hog), BoxCalibration{}));
  CHECK(same(vita::vision::landmark_box_calibration(""), BoxCalibration{}));
  for (const auto backend : {DetectorBackend::hog, DetectorBackend::ssd_mobilenet, DetectorBackend::tiny_face})
    CHECK(same(vita::vision::landmark_box_calibration(vita::vision::detector_backend_name(backend)),
               vita::vision::landmark_box_calibration(backend)));
  CHECK_THROWS_WITH(vita::vision::landmark_box_calibration("yolo"),
                    Contains("unknown detector") && Contains("\"yolo\""));

  // A face box event names its detector, and a wrong type is refused with the key.
  vita::vision::FaceBox box;
  box.width = box.height = 100;
  box.detector = "tiny_face";
  CHECK(vita::vision::parse_face_box(vita::vision::face_box_event(box)).detector == "tiny_face");
  box.detector.clear();
  CHECK(vita::vision::parse_face_box(vita::vision::face_box_event(box)).detector.empty());
  auto event = vita::vision::face_box_event(box);
  event.data["detector"] = 3;
  CHECK_THROWS_WITH(vita::vision::parse_face_box(event), Contains("data.detector"));
}

namespace {

namespace fs = std::filesystem;
using vita::vision::Landmarks;

// dlib's example photos (Debian's libdlib19.1 ships them with dlib's examples): PASCAL VOC
// group photos with faces of 35 to 110 px, and two larger portraits. None of them was used to
// fit the calibrations or to choose a detector setting.
const fs::path kDlibFaces = "/usr/share/doc/libdlib19.1/examples/faces";
const char* const kDlibPhotos[] = {"2007_007763.jpg", "2008_001009.jpg", "2008_001322.jpg",          "2008_002079.jpg",
                                   "2008_002470.jpg", "2008_002506.jpg", "2008_004176.jpg",          "2008_007676.jpg",
                                   "2009_004587.jpg", "bald_guys.jpg",   "Tom_Cruise_avp_2014_4.jpg"};

const vita::vision::LandmarkPredictor& predictor() {
  static const vita::vision::LandmarkPredictor p(vita::vision::kDefaultShapeModel);
  return p;
}

cv::Point2d centre(const cv::Rect2d& b) { return {b.x + b.width / 2, b.y + b.height / 2}; }

// The box of `found` whose centre is nearest the centre of `hog`, if within half its width.
std::optional<cv::Rect2d> same_face(const std::vector<vita::vision::Detection>& found, const cv::Rect2d& hog) {
  std::optional<cv::Rect2d> best;
  double nearest = hog.width / 2;
  for (const auto& d : found) {
    const double distance = cv::norm(centre(d.box) - centre(hog));
    if (distance < nearest) nearest = distance, best = d.box;
  }
  return best;
}

// One face that HOG finds, with the box of the same face from each of face-api's detectors
// (at detector.face's defaults) and the error HOG's own landmarks show when the photo is
// scaled by up to one step of HOG's pyramid (5/6 to 6/5) and shifted by a few pixels, the face
// found again and its box mapped back: how much the landmarks move with the box jitter of the
// detector they were trained on.
struct Face {
  cv::Mat gray;
  cv::Rect2d hog;
  std::optional<cv::Rect2d> tiny, ssd;
  std::optional<double> hog_jitter;  // none: found again at none of the scales (faces near 40 px)
};

std::vector<Face> faces_of(const cv::Mat& bgr, int upsample) {
  static vita::vision::FaceDetector tiny([] {
    vita::vision::DetectorOptions o;
    o.backend = DetectorBackend::tiny_face;
    o.tiny_model_dir = fs::path(VITA_FACE_API_DIR) / "model";
    return o;
  }());
  static vita::vision::FaceDetector ssd([] {
    vita::vision::DetectorOptions o;
    o.backend = DetectorBackend::ssd_mobilenet;
    o.ssd_model_dir = fs::path(VITA_FACE_API_DIR) / "model";
    return o;
  }());
  vita::vision::DetectorOptions hog_options;
  hog_options.upsample = upsample;  // the PASCAL photos' faces are below the 80 px HOG needs at 0
  vita::vision::HogFaceDetector hog(hog_options);
  cv::Mat gray;
  cv::cvtColor(bgr, gray, cv::COLOR_BGR2GRAY);
  const auto frame = vita::vision::frame_of(bgr, vita::msg::PixelFormat::bgr8);
  const auto tiny_found = tiny.detect(frame), ssd_found = ssd.detect(frame);
  // HOG's pyramid steps by 5/6: scaling the photo by up to one step moves a face to where
  // the pyramid sees it at another size, as a slightly nearer or farther face would be.
  struct Moved {
    double scale;
    cv::Point2d shift;
    std::vector<vita::vision::Detection> found;
  };
  std::vector<Moved> moved;
  for (const double scale : {5.0 / 6, 0.92, 1.08, 6.0 / 5}) {
    Moved m{scale, {3, 5}, {}};
    const cv::Mat warp = (cv::Mat_<double>(2, 3) << scale, 0, m.shift.x, 0, scale, m.shift.y);
    cv::Mat image;
    cv::warpAffine(gray, image, warp, cv::Size(cvRound(gray.cols * scale + 8), cvRound(gray.rows * scale + 8)));
    m.found = hog.detect(image);
    moved.push_back(std::move(m));
  }
  std::vector<Face> faces;
  for (const auto& h : hog.detect(gray)) {
    Face f{gray, h.box, same_face(tiny_found, h.box), same_face(ssd_found, h.box), std::nullopt};
    const Landmarks reference = predictor().predict(gray, h.box);
    double sum = 0;
    int seen = 0;
    for (const auto& m : moved) {
      const cv::Rect2d expected(h.box.x * m.scale + m.shift.x, h.box.y * m.scale + m.shift.y, h.box.width * m.scale,
                                h.box.height * m.scale);
      const auto again = same_face(m.found, expected);
      if (!again) continue;
      const cv::Rect2d back((again->x - m.shift.x) / m.scale, (again->y - m.shift.y) / m.scale, again->width / m.scale,
                            again->height / m.scale);
      sum += vita::vision::landmark_error(predictor().predict(gray, back), reference);
      ++seen;
    }
    if (seen > 0) f.hog_jitter = sum / seen;
    faces.push_back(f);
  }
  return faces;
}

std::vector<Face> demo_faces() {
  std::vector<Face> all;
  for (int n = 1; n <= 6; ++n)
    for (auto& f : faces_of(vision_test::read_photo(n), 0)) all.push_back(std::move(f));
  return all;
}

std::vector<Face> dlib_faces() {
  std::vector<Face> all;
  for (const char* name : kDlibPhotos) {
    const fs::path file = kDlibFaces / name;
    const cv::Mat image = cv::imread(file.string(), cv::IMREAD_COLOR);
    INFO(file.string() << ": Debian's libdlib19.1 (dlib's example photos)");
    REQUIRE_FALSE(image.empty());
    for (auto& f : faces_of(image, image.cols < 1000 ? 1 : 0)) all.push_back(std::move(f));
  }
  return all;
}

double median(std::vector<double> v) {
  REQUIRE_FALSE(v.empty());
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

struct Errors {
  std::vector<double> raw, calibrated, hog_jitter;
};

// Each backend's landmarks, from its box as it is and calibrated, against HOG's on the faces
// both found.
Errors errors(const std::vector<Face>& faces, DetectorBackend backend) {
  const BoxCalibration calibration = vita::vision::landmark_box_calibration(backend);
  Errors e;
  for (const auto& f : faces) {
    const auto& box = backend == DetectorBackend::tiny_face ? f.tiny : f.ssd;
    if (!box) continue;
    const Landmarks reference = predictor().predict(f.gray, f.hog);
    e.raw.push_back(vita::vision::landmark_error(predictor().predict(f.gray, *box), reference));
    e.calibrated.push_back(
        vita::vision::landmark_error(predictor().predict(f.gray, calibration.apply(*box)), reference));
    if (f.hog_jitter) e.hog_jitter.push_back(*f.hog_jitter);
  }
  return e;
}

}  // namespace

TEST_CASE("landmarks from calibrated tiny_face and SSD boxes agree with HOG's as HOG agrees with itself",
          "[vision][landmarks][calibration]") {
  const auto demo = demo_faces();
  const auto others = dlib_faces();
  CHECK(demo.size() == 19);
  for (const auto backend : {DetectorBackend::tiny_face, DetectorBackend::ssd_mobilenet}) {
    const char* name = vita::vision::detector_backend_name(backend);
    CAPTURE(name);
    // The shipped calibration is the one fitted on the demo photos' faces.
    std::vector<vita::vision::BoxPair> pairs;
    for (const auto& f : demo) {
      const auto& box = backend == DetectorBackend::tiny_face ? f.tiny : f.ssd;
      REQUIRE(box);
      pairs.push_back({*box, f.hog});
    }
    const BoxCalibration fitted = vita::vision::fit_box_calibration(pairs);
    std::printf("%s fitted: offset %.4f %.4f scale %.4f %.4f\n", name, fitted.offset_x, fitted.offset_y, fitted.scale_x,
                fitted.scale_y);
    const BoxCalibration shipped = vita::vision::landmark_box_calibration(backend);
    CHECK(shipped.offset_x == Approx(fitted.offset_x).margin(0.005));
    CHECK(shipped.offset_y == Approx(fitted.offset_y).margin(0.005));
    CHECK(shipped.scale_x == Approx(fitted.scale_x).margin(0.005));
    CHECK(shipped.scale_y == Approx(fitted.scale_y).margin(0.005));

    for (const auto* set : {&demo, &others}) {
      const Errors e = errors(*set, backend);
      std::printf(
          "%s on %s: %zu of %zu HOG faces; landmark error / inter-ocular: raw median %.4f (mean %.4f), "
          "calibrated median %.4f (mean %.4f); HOG under jitter median %.4f (mean %.4f, %zu faces)\n",
          name, set == &demo ? "the demo photos (fitted on)" : "dlib's photos (not fitted on)", e.raw.size(),
          set->size(), median(e.raw), mean(e.raw), median(e.calibrated), mean(e.calibrated), median(e.hog_jitter),
          mean(e.hog_jitter), e.hog_jitter.size());
      // Nearly every HOG face is found by the network too (two PASCAL faces of 40 px are not).
      CHECK(e.raw.size() + 2 >= set->size());
      // Agreement: the calibrated boxes' landmarks lie within twice the distance (median over
      // the faces) that HOG's own landmarks move when the face changes size by up to a step
      // of HOG's pyramid; the heavy tail of both (turned faces, where the predictor is
      // unstable under any box change) is why the median is compared. Uncalibrated boxes
      // fail this: 2.8 to 10 times the jitter (README: box calibration).
      const double threshold = 2 * median(e.hog_jitter);
      CHECK(median(e.calibrated) < threshold);
      CHECK(median(e.raw) > threshold);
      // On 300-W a fit is usually counted as failed from an error of 0.08 of the inter-ocular
      // distance; the calibrated median is well inside that.
      CHECK(median(e.calibrated) < 0.03);
    }
    std::fflush(stdout);
  }
}

TEST_CASE("detector.face_landmarks fits each box calibrated for the detector it names",
          "[vision][landmarks][calibration]") {
  vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  auto node = vita::test::configured_node(registry, "detector.face_landmarks", nlohmann::json::object());
  vita::testing::RecordingContext ctx("landmarks");
  node->start(ctx);
  const cv::Mat image = vision_test::read_photo(3);
  auto frame = vita::vision::frame_of(image, vita::msg::PixelFormat::bgr8);
  frame.header.seq = 7;
  node->on_message(ctx, vita::Input{"frames", frame.to_message(), 0});
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);

  // sample3's middle face, boxed as the tiny face detector boxes it (about 1.3 x HOG's).
  vita::vision::FaceBox box;
  box.x = 1030, box.y = 250, box.width = 250, box.height = 270;
  box.frame_seq = 7;
  const std::vector<std::pair<std::string, BoxCalibration>> cases = {
      {"tiny_face", vita::vision::landmark_box_calibration(DetectorBackend::tiny_face)},
      {"ssd_mobilenet", vita::vision::landmark_box_calibration(DetectorBackend::ssd_mobilenet)},
      {"hog", BoxCalibration{}},
      {"", BoxCalibration{}},      // a box that does not say: as it is
      {"yolo", BoxCalibration{}},  // an unknown detector: as it is (with a warning)
  };
  for (const auto& [detector, calibration] : cases) {
    CAPTURE(detector);
    box.detector = detector;
    ctx.published.clear();
    node->on_message(ctx, vita::Input{"faces", vita::vision::face_box_event(box).to_message(), 0});
    const auto points = ctx.on<vita::msg::FeatureVector>("landmarks");
    REQUIRE(points.size() == 1);
    const Landmarks want = predictor().predict(gray, calibration.apply(box.rect()));
    for (int i = 0; i < vita::vision::kLandmarkCount; ++i) {
      CHECK(points[0].values[i] == want[static_cast<std::size_t>(i)].x);
      CHECK(points[0].values[vita::vision::kLandmarkCount + i] == want[static_cast<std::size_t>(i)].y);
    }
    // The box goes on as it came, for the expression net.
    const auto passed = ctx.on<vita::msg::Event>("faces");
    REQUIRE(passed.size() == 1);
    CHECK(passed[0].data["width"] == box.width);
    CHECK(passed[0].data["x"] == box.x);
  }
  // The calibration moves the tiny box's landmarks: they differ from the raw box's.
  const Landmarks raw = predictor().predict(gray, box.rect());
  const Landmarks calibrated =
      predictor().predict(gray, vita::vision::landmark_box_calibration(DetectorBackend::tiny_face).apply(box.rect()));
  CHECK(vita::vision::landmark_error(raw, calibrated) > 0.01);
  node->stop(ctx);
}
