// detector.face: every face in each frame (face-api's tiny face detector by default, dlib's HOG
// frontal detector or face-api's SSD MobileNet v1), with a box and a confidence, and the coachee: the largest, most
// central face, followed across frames by overlap. README.md documents ports, parameters, the backends and the tracking
// rules.
#include "vita_face_net/expression_net.hpp"
#include "vita_vision/face_box.hpp"
#include "vita_vision/face_detector.hpp"

#include <vita/vita.hpp>

#include <filesystem>
#include <optional>
#include <stdexcept>

namespace {

namespace fs = std::filesystem;

using vita::vision::Detection;

class FaceDetector final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.face", vita::Kind::detector,
                     "Face boxes with confidence (dlib HOG, face-api's SSD MobileNet v1 or tiny face detector) and the "
                     "tracked coachee "
                     "(largest, most central face)");
    c.version = "0.1.0";
    c.input("frames", "video", "Camera or image-sequence frames (gray8, rgb8, bgr8, rgba8, bgra8)");
    c.output("faces", "event",
             "One event per face per frame: label \"face\", probability = confidence, "
             "data {x, y, width, height, frame_seq, score, full_scan, coachee, track_id (the coachee only)}");
    c.output("coachee", "event", "The tracked coachee's box, one event per frame in which it is seen (same data)");
    c.param("backend", vita::ParamType::string,
            "\"tiny_face\": face-api's tiny face detector (frontal, turned and bowed faces, the fastest; boxes "
            "calibrated for the landmarks); \"hog\": dlib's HOG frontal detector (frontal faces only); "
            "\"ssd_mobilenet\": face-api's SSD MobileNet v1 (turned and bowed faces too, at several times the tiny "
            "detector's cost; README: the choice)")
        .def("tiny_face")
        .one_of({"hog", "ssd_mobilenet", "tiny_face"});
    c.param("model_dir", vita::ParamType::path,
            "ssd_mobilenet, tiny_face: folder with the model's weights manifest (ssd_mobilenetv1_model- or "
            "tiny_face_detector_model-weights_manifest.json) and its .bin; empty: the plugin's data folder "
            "(share/vita/detector.face)")
        .def("");
    c.param("input_size", vita::ParamType::integer,
            "tiny_face: the network's input side for a whole frame, a multiple of 32 (512: the smallest of face-api's "
            "sizes that finds every face of its demo photos)")
        .def(512)
        .range(32, 2048);
    c.param("region_input_size", vita::ParamType::integer,
            "tiny_face: the input side for the tracked region scanned between whole-frame scans, a multiple of 32 "
            "(README: why 160)")
        .def(160)
        .range(32, 2048);
    c.param("close_input_size", vita::ParamType::integer,
            "tiny_face: whole frames are scanned again at this input side, a multiple of 32, for faces too large for "
            "input_size (a coachee close to the camera); 0: not (README: input size and face size)")
        .def(160)
        .range(0, 2048);
    c.param("score_threshold", vita::ParamType::number,
            "tiny_face: faces scoring at or below this are dropped (face-api's scoreThreshold; 0.3 keeps the demo "
            "photos' profile face, which scores 0.31; min_confidence does not apply to tiny_face)")
        .def(0.3)
        .range(0.01, 0.99);
    c.param("max_results", vita::ParamType::integer, "At most this many faces per frame, best first")
        .def(100)
        .range(1, 1000);
    c.param("upsample", vita::ParamType::integer,
            "hog: image doublings before the scan: 0 finds faces from about 80 px, 1 from 40 px, 2 from 20 px (each "
            "~4x slower)")
        .def(0)
        .range(0, 2);
    c.param("max_width", vita::ParamType::integer,
            "hog: frames wider than this are scaled down for the scan (0: never)")
        .def(0)
        .range(0, 16384);
    c.param("threshold", vita::ParamType::number,
            "hog: SVM margin a window must exceed to be a face (dlib's own default is 0; README: why 0.2)")
        .def(0.2)
        .range(-2.0, 5.0);
    c.param("min_confidence", vita::ParamType::number,
            "Faces with a lower confidence are not published (the SSD's score threshold, face-api's default 0.5; "
            "every HOG face above threshold 0.2 has confidence > 0.6)")
        .def(0.5)
        .range(0.0, 0.999);
    c.param("track_min_iou", vita::ParamType::number, "Overlap with the last coachee box that continues the track")
        .def(0.3)
        .range(0.01, 1.0);
    c.param("track_max_missed", vita::ParamType::integer,
            "Frames the coachee may be missing before another face is chosen")
        .def(15)
        .range(0, 100000);
    c.param("centre_weight", vita::ParamType::number,
            "How much distance from the frame centre counts against a face's size when choosing the coachee")
        .def(1.0)
        .range(0.0, 1.0);
    c.param("search_margin", vita::ParamType::number,
            "While tracking, scan only the last coachee box grown by this factor of its size on every side "
            "(0: always the whole frame); the whole frame is still scanned every `full_scan_every` frames")
        .def(0.5)
        .range(0.0, 10.0);
    c.param("full_scan_every", vita::ParamType::integer, "With search_margin > 0: frames between whole-frame scans")
        .def(10)
        .range(1, 100000);
    return c;
  }

  void configure(const vita::Params& p) override {
    vita::vision::DetectorOptions d;
    d.backend = vita::vision::parse_detector_backend(p.get<std::string>("backend"));
    d.min_confidence = p.get<double>("min_confidence");
    d.max_results = p.get<int>("max_results");
    if (d.backend == vita::vision::DetectorBackend::ssd_mobilenet && d.min_confidence <= 0)
      throw vita::ConfigError(
          "min_confidence", "must be above 0 with backend \"ssd_mobilenet\", got " + std::to_string(d.min_confidence));
    d.upsample = p.get<int>("upsample");
    d.max_width = p.get<int>("max_width");
    d.threshold = p.get<double>("threshold");
    d.tiny_input_size = p.get<int>("input_size");
    d.tiny_region_input_size = p.get<int>("region_input_size");
    d.tiny_close_input_size = p.get<int>("close_input_size");
    d.tiny_score_threshold = p.get<double>("score_threshold");
    for (const char* key : {"input_size", "region_input_size", "close_input_size"})
      if (p.get<int>(key) % 32 != 0)
        throw vita::ConfigError(key, "must be a multiple of 32, got " + std::to_string(p.get<int>(key)));
    vita::vision::TrackerOptions t;
    t.min_iou = p.get<double>("track_min_iou");
    t.max_missed = p.get<int>("track_max_missed");
    t.centre_weight = p.get<double>("centre_weight");
    vita::vision::FinderOptions f;
    f.search_margin = p.get<double>("search_margin");
    f.full_scan_every = p.get<int>("full_scan_every");
    if (d.backend != vita::vision::DetectorBackend::hog) {
      const bool ssd = d.backend == vita::vision::DetectorBackend::ssd_mobilenet;
      try {
        // Both networks' files sit in the same folder (face-api's model/ and its copy here).
        const fs::path dir = vita::vision::find_face_api_model(
            p.get<std::string>("model_dir"), {p.data_dir()},
            ssd ? vita::vision::kSsdModelManifest : vita::vision::kTinyFaceModelManifest);
        (ssd ? d.ssd_model_dir : d.tiny_model_dir) = dir;
        model_dir_ = dir;
        finder_.emplace(d, t, f);
      } catch (const vita::face_net::ModelError& e) {
        throw vita::ConfigError("model_dir", std::string(e.what()) + "; or set model_dir to a folder that holds it");
      }
    } else {
      finder_.emplace(d, t, f);
    }
    backend_ = d.backend;
  }

  void start(vita::Context& ctx) override {
    if (backend_ != vita::vision::DetectorBackend::hog)
      ctx.log().info("backend {}, model from {}", vita::vision::detector_backend_name(backend_), model_dir_.string());
    else ctx.log().info("backend hog");
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto frame = vita::msg::VideoFrame::from_message(in.message);
    const auto found = finder_->find(frame);
    for (std::size_t i = 0; i < found.faces.size(); ++i) {
      const auto& face = found.faces[i];
      vita::vision::FaceBox box;
      box.x = face.box.x;
      box.y = face.box.y;
      box.width = face.box.width;
      box.height = face.box.height;
      box.confidence = face.confidence;
      box.frame_seq = frame.header.seq;
      box.coachee = found.coachee && *found.coachee == i;
      // detector.face_landmarks calibrates the box by the backend that drew it.
      box.detector = vita::vision::detector_backend_name(backend_);
      if (box.coachee) box.track_id = finder_->tracker().track_id();
      const auto event = vita::vision::face_box_event(box, {{"score", face.score}, {"full_scan", found.full_scan}});
      ctx.publish("faces", event.to_message());
      if (box.coachee) ctx.publish("coachee", event.to_message());
    }
    ++frames_;
    faces_ += found.faces.size();
    if (found.coachee) ++coachee_frames_;
  }

  void stop(vita::Context& ctx) override {
    ctx.log().info("{} frame(s), {} face(s), coachee seen in {} frame(s), {} track(s)", frames_, faces_,
                   coachee_frames_, finder_->tracker().track_id());
  }

 private:
  std::optional<vita::vision::CoacheeFinder> finder_;
  vita::vision::DetectorBackend backend_ = vita::vision::DetectorBackend::tiny_face;
  fs::path model_dir_;
  std::size_t frames_ = 0, faces_ = 0, coachee_frames_ = 0;
};

}  // namespace

VITA_PLUGIN(FaceDetector)
