// Face detection with one of three backends: dlib's HOG frontal face detector (a linear SVM on
// HOG features over an image pyramid, trained on frontal and slightly turned faces; Debian's
// libdlib-dev), face-api's SSD MobileNet v1 (a convolutional network, in C++ in
// vita::face_net::SsdMobilenetV1, which also finds turned and bowed faces, at many times the cost)
// or face-api's tiny face detector (a small TinyYolov2, vita::face_net::TinyFaceDetector, which
// finds the turned faces too at about the HOG's cost); and the tracker that keeps one face,
// the coachee, across frames.
#pragma once

#include <vita/messages.hpp>

#include <opencv2/core.hpp>

#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace vita::vision {

struct Detection {
  cv::Rect2d box;    // frame pixels
  double score = 0;  // HOG: the SVM's margin (> threshold counts as a face); SSD, tiny_face: the face score
  double confidence =
      0;  // HOG: score squashed into (0, 1), 1 / (1 + exp(-score / 0.5)) (README); SSD, tiny_face: = score
};

enum class DetectorBackend { hog, ssd_mobilenet, tiny_face };
// "hog", "ssd_mobilenet" or "tiny_face"; throws std::invalid_argument naming the value otherwise.
DetectorBackend parse_detector_backend(const std::string& name);
const char* detector_backend_name(DetectorBackend backend);

// The file name of face-api's SSD model manifest (its .bin sits beside it).
inline constexpr const char* kSsdModelManifest = "ssd_mobilenetv1_model-weights_manifest.json";
inline constexpr const char* kTinyFaceModelManifest = "tiny_face_detector_model-weights_manifest.json";

struct DetectorOptions {
  // tiny_face: of the three, it finds the most faces (all 22 of face-api's demo photos, where
  // HOG finds the 19 frontal ones) at the least cost per frame (plugins/detector/face/README.md).
  DetectorBackend backend = DetectorBackend::tiny_face;
  // hog and ssd_mobilenet: faces with a lower confidence are dropped (the SSD's score threshold,
  // whose default 0.5 is face-api's; every HOG box above threshold 0.2 has confidence > 0.6).
  // tiny_face has its own threshold, tiny_score_threshold. Every backend: at most max_results
  // faces are kept, best first.
  double min_confidence = 0.5;
  int max_results = 100;
  // ssd_mobilenet: the folder of face-api's ssd_mobilenetv1_model files.
  std::filesystem::path ssd_model_dir;
  // tiny_face: the folder of face-api's tiny_face_detector_model files.
  std::filesystem::path tiny_model_dir;
  // tiny_face: the network's input side for a whole frame (a multiple of 32). 512 is the
  // smallest of face-api's 320, 416, 512, 608 that finds all 22 faces of its demo photos with
  // no background box (at 416 sample2's profile scores below 0.3 and two boxes between faces
  // above it; at 608 the profile is lost again).
  int tiny_input_size = 512;
  // tiny_face: the input side for a tracked region (detect_around). The region the finder
  // cuts is the coachee's box grown by half its size on every side, so the face fills about
  // half of it; measured on the 22 faces of the demo photos (each region cut around the face's
  // box at 512), 160 finds every one (the weakest at 0.43; IoU > 0.5 with the whole-frame
  // box), 128, 192, 224 miss one each, 256 and 320 miss three (the face is then too large for
  // the network's anchors), at a tenth of the cost of 512.
  int tiny_region_input_size = 160;
  // tiny_face: whole frames are scanned a second time at this input side (0: not), for faces
  // too large for tiny_input_size: a coachee at arm's length from a 640x480 camera (a face a
  // third of the frame wide and more) becomes larger than the network's largest anchor at 512
  // and is missed, as the tracked region's face would be. The same face filling about half of
  // the image is what 160 finds in the tracked region, and on 640x480 views of the 22 faces
  // of the demo photos, 512 alone finds 19, 15 and 12 of them at 200, 250 and 300 px wide,
  // 512 with a second scan at 160 22, 21 and 20 (README: input size and face size), for about
  // 8% more per whole-frame scan. The two scans' boxes go through one suppression.
  int tiny_close_input_size = 160;
  // tiny_face: face-api's scoreThreshold. 0.3 keeps every face of the demo photos at 512 (the
  // weakest, sample2's profile, scores 0.31) and no background box (the strongest there is
  // 0.23); face-api's own default 0.5 loses that profile.
  double tiny_score_threshold = 0.3;
  // The rest is the HOG backend's.
  // Upsampling of the image before the scan (0..2): each step doubles the side, finding faces
  // down to about 40 (1) or 20 (2) pixels instead of 80, at about 4x the time.
  int upsample = 0;
  // Frames wider than this are scaled down for the scan (0: never); boxes come back in frame
  // pixels. Faces then need to be about 80 * width / max_width pixels to be found.
  int max_width = 0;
  // The SVM margin a window must exceed. dlib's own default is 0; 0.2 drops the one false box
  // that 0 gives on face-api's demo photos (a round badge at 0.03) and keeps every face it
  // finds there (the weakest at 0.48). Negative finds turned faces too, with false boxes.
  double threshold = 0.2;
};

double squash_score(double score);

class HogFaceDetector {
 public:
  explicit HogFaceDetector(DetectorOptions options = {});
  ~HogFaceDetector();
  HogFaceDetector(HogFaceDetector&&) noexcept;
  HogFaceDetector& operator=(HogFaceDetector&&) noexcept;

  // Every face in an 8-bit gray image, best score first. Not thread-safe (one per node).
  std::vector<Detection> detect(const cv::Mat& gray);
  // Faces inside `region` (clipped to the image) only: the tracker's fast path.
  std::vector<Detection> detect_in(const cv::Mat& gray, cv::Rect region);

  const DetectorOptions& options() const { return options_; }

 private:
  struct Impl;
  DetectorOptions options_;
  std::unique_ptr<Impl> impl_;
};

// The detector of detector.face: HOG, SSD or tiny face by options.backend, on a video frame
// (any pixel format detector.face accepts), boxes in frame pixels, best first, at most
// max_results, none below min_confidence (tiny_face: none at or below tiny_score_threshold).
// A network's model is loaded by the constructor (throws vita::face_net::ModelError naming the
// file). Not thread-safe (one per node).
class FaceDetector {
 public:
  explicit FaceDetector(DetectorOptions options = {});
  ~FaceDetector();
  FaceDetector(FaceDetector&&) noexcept;
  FaceDetector& operator=(FaceDetector&&) noexcept;

  std::vector<Detection> detect(const vita::msg::VideoFrame& frame);
  // Faces inside `region` (clipped to the frame) only, boxes still in frame pixels. For the
  // networks the region is cut out and scaled to the network's input as a whole frame is
  // (SSD 512x512, tiny face tiny_input_size).
  std::vector<Detection> detect_in(const vita::msg::VideoFrame& frame, cv::Rect region);
  // The same for a region cut around one tracked face (CoacheeFinder's scans between full
  // ones), where the face fills a good part of the region: the tiny face detector then runs
  // at tiny_region_input_size; the other backends as detect_in.
  std::vector<Detection> detect_around(const vita::msg::VideoFrame& frame, cv::Rect region);

  const DetectorOptions& options() const { return options_; }

 private:
  // The faces of the region, the tiny face detector run at each of `tiny_sizes` (0: skipped)
  // and the boxes of all of them through face-api's suppression.
  std::vector<Detection> scan(const vita::msg::VideoFrame& frame, cv::Rect region,
                              std::initializer_list<int> tiny_sizes);

  struct Impl;
  DetectorOptions options_;
  std::unique_ptr<Impl> impl_;
};

// Where a face-api model is: `explicit_dir` if given (unchecked: loading it names what is
// wrong), else the first of `candidates` that holds `manifest`. Throws vita::face_net::ModelError
// naming every place looked.
std::filesystem::path find_face_api_model(const std::filesystem::path& explicit_dir,
                                          const std::vector<std::filesystem::path>& candidates,
                                          const std::string& manifest);

// Intersection over union of two boxes, 0 when they do not overlap.
double iou(const cv::Rect2d& a, const cv::Rect2d& b);

struct TrackerOptions {
  double min_iou = 0.3;        // a detection continues the track when it overlaps this much
  int max_missed = 15;         // frames without a match before the track is given up
  double centre_weight = 1.0;  // how much centrality counts against size when choosing (README)
};

// Chooses the coachee, the largest and most central face, when there is no track, and then
// follows that face: each frame the detection that overlaps the last box most continues the
// track, even if another face has become larger. A track survives `max_missed` frames
// without a match (the face turned away, a missed detection), then a new choice is made.
class CoacheeTracker {
 public:
  explicit CoacheeTracker(TrackerOptions options = {}) : options_(options) {}

  // The index of the coachee in `detections`, or none (no face, or the tracked face is
  // missing this frame). `frame_size` is the frame's size, for centrality.
  std::optional<std::size_t> update(const std::vector<Detection>& detections, cv::Size frame_size);

  bool tracking() const { return last_.has_value(); }
  const std::optional<cv::Rect2d>& last_box() const { return last_; }
  std::int64_t track_id() const { return track_id_; }
  int missed() const { return missed_; }
  void reset();

  // The choice score of a box: its area as a fraction of the frame times
  // (1 - centre_weight * d), d = distance of its centre from the frame's centre over the half
  // diagonal, so a centred face wins over an equally large one at the edge.
  double choice_score(const cv::Rect2d& box, cv::Size frame_size) const;

 private:
  TrackerOptions options_;
  std::optional<cv::Rect2d> last_;
  std::int64_t track_id_ = 0;  // 0 before the first track; each new track counts up
  int missed_ = 0;
};

// Detection and tracking per frame as detector.face runs them: while a coachee is tracked,
// only the last coachee box grown by `search_margin` of its size on every side is scanned,
// and the whole frame every `full_scan_every` frames (and whenever no coachee is tracked), so
// the cost per frame falls to that of the region on most frames. Faces away from the coachee
// are then reported on the full scans only. search_margin 0 scans the whole frame always.
struct FinderOptions {
  double search_margin = 0.5;
  int full_scan_every = 10;
};

class CoacheeFinder {
 public:
  CoacheeFinder(DetectorOptions detector, TrackerOptions tracker, FinderOptions finder)
      : detector_(detector), tracker_(tracker), options_(finder) {}

  struct Result {
    std::vector<Detection> faces;        // best score first
    std::optional<std::size_t> coachee;  // index into faces
    bool full_scan = true;
  };
  Result find(const vita::msg::VideoFrame& frame);

  const CoacheeTracker& tracker() const { return tracker_; }
  FaceDetector& detector() { return detector_; }
  void reset() {
    tracker_.reset();
    since_full_scan_ = 0;
  }

 private:
  FaceDetector detector_;
  CoacheeTracker tracker_;
  FinderOptions options_;
  int since_full_scan_ = 0;
};

}  // namespace vita::vision
