// Facial action units estimated geometrically from the 68 dlib/iBUG landmarks, in OpenFace
// 2.2's naming and order, against the coachee's own neutral face learnt over the first span of
// the stream. The formulas and their limits are in the plugin's README.md and
// docs/facial-action-units.md; the constants here are the ones those pages quote.
#pragma once

#include <array>
#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace vita::face_action {

inline constexpr std::size_t kLandmarkCount = 68;
inline constexpr std::size_t kIntensityCount = 17;  // AUxx_r
inline constexpr std::size_t kPresenceCount = 18;   // AUxx_c (AU28 has presence only)
inline constexpr std::size_t kFeatureCount = kIntensityCount + kPresenceCount;

// The AUs with an intensity, in OpenFace's column order; the presences follow in the same
// order with AU28 inserted before AU45.
inline constexpr std::array<std::string_view, kIntensityCount> kIntensityAus = {
    "AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12",
    "AU14", "AU15", "AU17", "AU20", "AU23", "AU25", "AU26", "AU45"};
inline constexpr std::array<std::string_view, kPresenceCount> kPresenceAus = {
    "AU01", "AU02", "AU04", "AU05", "AU06", "AU07", "AU09", "AU10", "AU12",
    "AU14", "AU15", "AU17", "AU20", "AU23", "AU25", "AU26", "AU28", "AU45"};

// The 35 feature names of one frame, as OpenFace's CSV writes them (columns 679-713):
// AU01_r .. AU45_r, then AU01_c .. AU45_c.
const std::vector<std::string>& feature_names();

// One frame's 35 values in feature_names() order: intensities 0..5, presences 0 or 1.
using ActionFeatures = std::array<double, kFeatureCount>;

struct Point {
  double x = 0, y = 0;  // image pixels, y grows downwards
};
using Landmarks = std::array<Point, kLandmarkCount>;

// Head rotation in radians as OpenFace writes it (pose_Rx pitch, pose_Ry yaw, pose_Rz roll);
// unknown when the landmark source has no pose.
struct HeadPose {
  double pitch = 0, yaw = 0, roll = 0;
  bool known = false;
};

// The geometric measures the AUs are read from, each a distance in units of the face's
// inter-ocular distance (outer eye corners) after the roll is undone, or a ratio.
enum Measure : std::size_t {
  inner_brow_height,  // inner brow ends above the inner eye corners
  outer_brow_height,  // outer brow ends above the outer eye corners
  brow_gap,           // between the inner brow ends, horizontally
  brow_height,        // the ten brow points above the four eye corners, on average
  eye_aspect,         // eye aspect ratio (Soukupova and Cech 2016), both eyes averaged
  lid_to_corner,      // lower lid down to the mouth corner of the same side
  nose_wing,          // nostril wings below the inner eye corners
  upper_lip,          // top of the upper lip below the nose base (point 33)
  corner_drop,        // mouth corners below the nose base
  mouth_width,        // between the mouth corners
  lip_thickness,      // red of both lips (outer minus inner lip contour), vertically
  lower_lip,          // bottom of the lower lip below the nose base
  inner_aperture,     // between the inner lip contours (0 when closed)
  chin_drop,          // chin tip below the nose base
  kMeasureCount
};
using Measures = std::array<double, kMeasureCount>;
const std::array<std::string_view, kMeasureCount>& measure_names();

// The measures of one face. Throws std::invalid_argument when the outer eye corners coincide
// (no scale), which no real landmark fit produces.
Measures measure(const Landmarks& points, const HeadPose& pose);

// The coachee's neutral face: per measure, the median and the spread (1.4826 x median absolute
// deviation) of the frames in the first `span_s` seconds after the first face. Until the span is
// over, the frames so far stand for it.
class NeutralBaseline {
 public:
  explicit NeutralBaseline(double span_s = 10.0) : span_s_(span_s) {}
  // Offers a frame at time t_s (seconds, any origin, non-decreasing).
  void offer(const Measures& m, double t_s);
  bool ready() const { return ready_; }
  std::size_t samples() const { return samples_.size(); }
  double span_s() const { return span_s_; }
  const Measures& median() const { return median_; }
  const Measures& spread() const { return spread_; }

 private:
  void recompute();
  double span_s_;
  std::optional<double> first_t_;
  bool ready_ = false;
  std::vector<Measures> samples_;
  Measures median_{}, spread_{};
};

// How far a measure must move from neutral for intensity 5, per AU. The defaults are the
// documented ones; a lab may change any of them (parameter `full_scale` of the plugin).
struct EstimatorOptions {
  double baseline_s = 10.0;                  // the neutral span
  double noise_margin = 2.0;                 // movements within this many spreads of neutral count as 0
  double presence_threshold = 1.0;           // AUxx_c = 1 when AUxx_r reaches this
  std::map<std::string, double> full_scale;  // AU name -> full-scale movement (overrides)
};
// The default full-scale movement of every AU that has one (AU28 included: a fraction of the
// neutral lip thickness left).
const std::map<std::string, double>& default_full_scale();

class ActionUnitEstimator {
 public:
  explicit ActionUnitEstimator(EstimatorOptions options = {});
  // One frame at time t_s: the 35 features, against the neutral baseline (which this frame
  // also feeds while it is being learnt).
  ActionFeatures estimate(const Landmarks& points, const HeadPose& pose, double t_s);
  // The features from measures already taken (what estimate() does after measure()).
  ActionFeatures from_measures(const Measures& m, double t_s);
  const NeutralBaseline& baseline() const { return baseline_; }

 private:
  double scale(const char* au) const;
  EstimatorOptions options_;
  NeutralBaseline baseline_;
  std::map<std::string, double> full_scale_;
};

// Means over whole seconds, the rate the rupture detector reads (1 s resampling, as the
// original resampled OpenFace's output): second k covers [t0 + k, t0 + k + 1) where t0 is the
// first frame's time. Intensities are averaged; a presence becomes the fraction of the
// second's frames in which the AU was present. Seconds without frames between two with frames
// are reported with zeros and `frames = 0`, as OpenFace writes 0 for frames it could not track.
class PerSecondSummary {
 public:
  struct Second {
    long long index = 0;  // seconds since the first frame
    double start_s = 0;   // t0 + index, on the frames' clock
    int frames = 0;
    ActionFeatures mean{};
  };
  // Adds a frame; returns the seconds this frame closed (none while the second goes on).
  std::vector<Second> add(double t_s, const ActionFeatures& f);
  // The second in progress, if any (at the end of the stream).
  std::vector<Second> flush();

 private:
  Second close_current();
  std::optional<double> t0_;
  long long current_ = -1;
  int frames_ = 0;
  ActionFeatures sum_{};
};

}  // namespace vita::face_action
