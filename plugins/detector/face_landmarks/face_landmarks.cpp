// detector.face_landmarks: 68 landmarks (dlib's shape predictor) and head pose (solvePnP) of
// each face box, published under OpenFace's CSV names so that detector.face_action and the
// OpenFace CSV reader feed the same port; the box goes on unchanged with its frame, for
// detector.face_expression. README.md documents ports, parameters and the pose convention.
#include "vita_vision/face_landmarks.hpp"
#include "vita_vision/face_box.hpp"

#include <vita/vita.hpp>

#include <optional>

namespace {

class FaceLandmarks final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.face_landmarks", vita::Kind::detector,
                     "68 facial landmarks (dlib shape predictor) and head pose (solvePnP) per face box");
    c.version = "0.1.0";
    c.input("frames", "video", "The frames the boxes were found in (gray8, rgb8, bgr8, rgba8, bgra8)");
    c.input("faces", "event",
            "Face boxes (label \"face\", data {x, y, width, height, frame_seq}), e.g. detector.face/coachee");
    c.output("landmarks", "features",
             "Per face: x_0..x_67, y_0..y_67 (pixels), pose_Rx, pose_Ry, pose_Rz (radians, OpenFace's convention)");
    c.output("faces", "event",
             "Each box that was measured, as it came, with data.landmarks = 68 and data.reprojection_error_px");
    c.param("model", vita::ParamType::path, "dlib 68-point shape predictor file (Debian: libdlib-data)")
        .def(vita::vision::kDefaultShapeModel);
    c.param("focal_length_px", vita::ParamType::number,
            "Camera focal length in pixels for the pose (0: the frame width, a usual webcam guess)")
        .def(0.0)
        .range(0.0, 100000.0);
    c.param("frame_buffer", vita::ParamType::integer,
            "Recent frames kept for boxes that arrive after their frame (the detector's delay in frames, and more)")
        .def(32)
        .range(1, 256);
    c.param("min_face_pixels", vita::ParamType::integer, "Boxes narrower or lower than this are skipped")
        .def(20)
        .range(1, 4096);
    return c;
  }

  void configure(const vita::Params& p) override {
    model_ = p.get<std::string>("model");
    try {
      predictor_.emplace(model_);
    } catch (const vita::vision::ModelFileError& e) {
      throw vita::ConfigError("model", e.what());
    }
    focal_px_ = p.get<double>("focal_length_px");
    matcher_.set_capacity(p.get<std::size_t>("frame_buffer"));
    min_face_pixels_ = p.get<int>("min_face_pixels");
  }

  void start(vita::Context& ctx) override { ctx.log().info("shape predictor {}", model_); }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    auto handle = [&](const vita::msg::VideoFrame& frame, const vita::vision::FaceBox& box) {
      measure(ctx, frame, box);
    };
    if (in.port == "frames") {
      matcher_.add_frame(vita::msg::VideoFrame::from_message(in.message), handle);
      return;
    }
    const auto event = vita::msg::Event::from_message(in.message);
    if (event.label != "face") return;
    matcher_.add_box(vita::vision::parse_face_box(event), handle);
  }

  void stop(vita::Context& ctx) override {
    if (matcher_.dropped() > 0 || matcher_.waiting() > 0)
      ctx.log().warn("{} face box(es) never matched a buffered frame ({} still waiting at stop)",
                     matcher_.dropped() + matcher_.waiting(), matcher_.waiting());
    ctx.log().info("{} face(s) measured", measured_);
  }

 private:
  void measure(vita::Context& ctx, const vita::msg::VideoFrame& frame, const vita::vision::FaceBox& box) {
    if (box.width < min_face_pixels_ || box.height < min_face_pixels_) return;
    const cv::Mat gray = vita::vision::frame_gray(frame);
    // The predictor was trained on HOG boxes: another backend's box is first moved and scaled
    // to where HOG would have put it (README: box calibration).
    const auto points = predictor_->predict(gray, calibration(ctx, box.detector).apply(box.rect()));
    const auto pose = vita::vision::estimate_head_pose(points, gray.size(), focal_px_);
    ++measured_;

    vita::msg::FeatureVector features;
    features.names = vita::vision::landmark_feature_names();
    const auto values = vita::vision::landmark_feature_values(points, pose);
    features.values = Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
    ctx.publish("landmarks", features.to_message());

    // The box goes on as it came (face-api's expression net was trained on detector boxes),
    // after its landmarks, so a consumer of both sees them in that order.
    auto out = vita::vision::face_box_event(
        box, {{"landmarks", vita::vision::kLandmarkCount}, {"reprojection_error_px", pose.reprojection_error_px}});
    out.data["frame_seq"] = frame.header.seq;
    ctx.publish("faces", out.to_message());
  }

  // The calibration of boxes from `detector`; an unknown detector's boxes are taken as they
  // come, with one warning.
  vita::vision::BoxCalibration calibration(vita::Context& ctx, const std::string& detector) {
    if (detector == last_detector_) return last_calibration_;
    try {
      last_calibration_ = vita::vision::landmark_box_calibration(detector);
    } catch (const std::invalid_argument& e) {
      ctx.log().warn("{}; its boxes are used uncalibrated", e.what());
      last_calibration_ = {};
    }
    last_detector_ = detector;
    return last_calibration_;
  }

  std::string model_;
  std::optional<vita::vision::LandmarkPredictor> predictor_;
  std::string last_detector_;
  vita::vision::BoxCalibration last_calibration_;
  double focal_px_ = 0;
  vita::vision::FrameMatcher matcher_;
  int min_face_pixels_ = 20;
  std::size_t measured_ = 0;
};

}  // namespace

VITA_PLUGIN(FaceLandmarks)
