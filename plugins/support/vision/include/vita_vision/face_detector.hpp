// Face detection with dlib's HOG frontal face detector (a linear SVM on HOG features over an
// image pyramid, trained on frontal and slightly turned faces; Debian's libdlib-dev), and the
// tracker that keeps one face, the coachee, across frames.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

namespace vita_vision {

struct Detection {
  cv::Rect2d box;           // frame pixels
  double score = 0;         // the SVM's margin; > threshold counts as a face
  double confidence = 0;    // score squashed into (0, 1): 1 / (1 + exp(-score / 0.5)) (README)
};

struct DetectorOptions {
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

// Intersection over union of two boxes, 0 when they do not overlap.
double iou(const cv::Rect2d& a, const cv::Rect2d& b);

struct TrackerOptions {
  double min_iou = 0.3;       // a detection continues the track when it overlaps this much
  int max_missed = 15;        // frames without a match before the track is given up
  double centre_weight = 1.0; // how much centrality counts against size when choosing (README)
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
  double min_confidence = 0.0;
};

class CoacheeFinder {
 public:
  CoacheeFinder(DetectorOptions detector, TrackerOptions tracker, FinderOptions finder)
      : detector_(detector), tracker_(tracker), options_(finder) {}

  struct Result {
    std::vector<Detection> faces;      // best score first
    std::optional<std::size_t> coachee;  // index into faces
    bool full_scan = true;
  };
  Result find(const cv::Mat& gray);

  const CoacheeTracker& tracker() const { return tracker_; }
  void reset() {
    tracker_.reset();
    since_full_scan_ = 0;
  }

 private:
  HogFaceDetector detector_;
  CoacheeTracker tracker_;
  FinderOptions options_;
  int since_full_scan_ = 0;
};

}  // namespace vita_vision
