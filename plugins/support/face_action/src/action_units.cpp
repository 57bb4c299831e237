// Geometric action units: the measures of one face, the neutral baseline, the AU formulas and
// the per-second means. README.md gives every formula with its limits; keep them in step.
#include "vita_face_action/action_units.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace vita::face_action {

const std::vector<std::string>& feature_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (auto au : kIntensityAus) n.push_back(std::string(au) + "_r");
    for (auto au : kPresenceAus) n.push_back(std::string(au) + "_c");
    return n;
  }();
  return names;
}

const std::array<std::string_view, kMeasureCount>& measure_names() {
  static const std::array<std::string_view, kMeasureCount> names = {
      "inner_brow_height", "outer_brow_height", "brow_gap",       "brow_height", "eye_aspect",
      "lid_to_corner",     "nose_wing",         "upper_lip",      "corner_drop", "mouth_width",
      "lip_thickness",     "lower_lip",         "inner_aperture", "chin_drop"};
  return names;
}

namespace {

double distance(const Point& a, const Point& b) { return std::hypot(a.x - b.x, a.y - b.y); }

double eye_aspect_ratio(const Landmarks& p, std::size_t corner_a, std::size_t up1, std::size_t up2,
                        std::size_t corner_b, std::size_t low2, std::size_t low1) {
  const double width = distance(p[corner_a], p[corner_b]);
  if (width <= 0) return 0;
  return (distance(p[up1], p[low1]) + distance(p[up2], p[low2])) / (2.0 * width);
}

double median_of(std::vector<double>& v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  double m = *mid;
  if (v.size() % 2 == 0) m = (m + *std::max_element(v.begin(), mid)) / 2.0;
  return m;
}

}  // namespace

Measures measure(const Landmarks& raw, const HeadPose& pose) {
  // Undo the roll: rotate about the midpoint of the eyes so that the line through the two eye
  // centres is horizontal. Vertical measures are then rows of the upright face.
  Point right_eye, left_eye;  // the subject's right eye is on the image's left (36-41)
  for (std::size_t i = 36; i < 42; ++i) right_eye.x += raw[i].x / 6, right_eye.y += raw[i].y / 6;
  for (std::size_t i = 42; i < 48; ++i) left_eye.x += raw[i].x / 6, left_eye.y += raw[i].y / 6;
  const double angle = std::atan2(left_eye.y - right_eye.y, left_eye.x - right_eye.x);
  const double c = std::cos(-angle), s = std::sin(-angle);
  const Point centre{(right_eye.x + left_eye.x) / 2, (right_eye.y + left_eye.y) / 2};
  Landmarks p;
  for (std::size_t i = 0; i < kLandmarkCount; ++i) {
    const double dx = raw[i].x - centre.x, dy = raw[i].y - centre.y;
    p[i] = {c * dx - s * dy, s * dx + c * dy};
  }

  const double iod = distance(p[36], p[45]);
  if (!(iod > 1e-9)) throw std::invalid_argument("face landmarks: the outer eye corners 36 and 45 coincide");
  // Horizontal distances shrink with yaw as the inter-ocular distance does, so their ratio
  // needs nothing; vertical ones shrink with pitch instead, so they are brought back to the
  // frontal ratio by cos(yaw) / cos(pitch). Beyond 60 degrees the fit is not worth correcting.
  double vertical = 1.0 / iod, horizontal = 1.0 / iod;
  if (pose.known) {
    const double cy = std::max(0.5, std::cos(pose.yaw)), cp = std::max(0.5, std::cos(pose.pitch));
    vertical *= cy / cp;
  }
  auto y = [&](std::size_t i) { return p[i].y; };
  auto mean_y = [&](std::initializer_list<std::size_t> idx) {
    double sum = 0;
    for (auto i : idx) sum += p[i].y;
    return sum / static_cast<double>(idx.size());
  };

  Measures m{};
  m[inner_brow_height] = ((y(39) - y(21)) + (y(42) - y(22))) / 2 * vertical;
  m[outer_brow_height] = ((y(36) - y(17)) + (y(45) - y(26))) / 2 * vertical;
  m[brow_gap] = (p[22].x - p[21].x) * horizontal;
  m[brow_height] = (mean_y({36, 39, 42, 45}) - mean_y({17, 18, 19, 20, 21, 22, 23, 24, 25, 26})) * vertical;
  // The EAR is a ratio of a vertical to a horizontal distance: the same pose factor applies.
  const double pose_ratio = vertical * iod;
  m[eye_aspect] =
      (eye_aspect_ratio(p, 36, 37, 38, 39, 40, 41) + eye_aspect_ratio(p, 42, 43, 44, 45, 46, 47)) / 2 * pose_ratio;
  m[lid_to_corner] = ((y(48) - mean_y({40, 41})) + (y(54) - mean_y({46, 47}))) / 2 * vertical;
  m[nose_wing] = (mean_y({31, 35}) - mean_y({39, 42})) * vertical;
  m[upper_lip] = (y(51) - y(33)) * vertical;
  m[corner_drop] = (mean_y({48, 54}) - y(33)) * vertical;
  m[mouth_width] = (p[54].x - p[48].x) * horizontal;
  m[lip_thickness] = ((y(62) - y(51)) + (y(57) - y(66))) * vertical;
  m[lower_lip] = (y(57) - y(33)) * vertical;
  m[inner_aperture] = std::max(0.0, mean_y({65, 66, 67}) - mean_y({61, 62, 63})) * vertical;
  m[chin_drop] = (y(8) - y(33)) * vertical;
  return m;
}

void NeutralBaseline::offer(const Measures& m, double t_s) {
  if (ready_) return;
  if (!first_t_) first_t_ = t_s;
  if (t_s - *first_t_ >= span_s_ && !samples_.empty()) {
    ready_ = true;  // this frame is the first after the span; the median of the span stands
    return;
  }
  samples_.push_back(m);
  recompute();
}

void NeutralBaseline::recompute() {
  std::vector<double> column(samples_.size());
  for (std::size_t k = 0; k < kMeasureCount; ++k) {
    for (std::size_t i = 0; i < samples_.size(); ++i) column[i] = samples_[i][k];
    const double med = median_of(column);
    for (auto& v : column) v = std::abs(v - med);
    median_[k] = med;
    spread_[k] = 1.4826 * median_of(column);
  }
}

const std::map<std::string, double>& default_full_scale() {
  // Distances in inter-ocular distances (about 9 cm on an adult: 0.1 is about 9 mm);
  // fractions for the ratio measures (eye aspect, lip thickness).
  static const std::map<std::string, double> table = {
      {"AU01", 0.10}, {"AU02", 0.10}, {"AU04", 0.08}, {"AU05", 0.40}, {"AU06", 0.08}, {"AU07", 0.40},
      {"AU09", 0.05}, {"AU10", 0.06}, {"AU12", 0.08}, {"AU14", 0.12}, {"AU15", 0.06}, {"AU17", 0.06},
      {"AU20", 0.12}, {"AU23", 0.50}, {"AU25", 0.20}, {"AU26", 0.20}, {"AU28", 0.35}, {"AU45", 0.50}};
  return table;
}

ActionUnitEstimator::ActionUnitEstimator(EstimatorOptions options)
    : options_(std::move(options)), baseline_(options_.baseline_s), full_scale_(default_full_scale()) {
  for (const auto& [au, v] : options_.full_scale) {
    if (!full_scale_.count(au)) throw std::invalid_argument("full_scale: unknown action unit '" + au + "'");
    if (!(v > 0)) throw std::invalid_argument("full_scale." + au + ": must be > 0");
    full_scale_[au] = v;
  }
}

double ActionUnitEstimator::scale(const char* au) const { return full_scale_.at(au); }

ActionFeatures ActionUnitEstimator::estimate(const Landmarks& points, const HeadPose& pose, double t_s) {
  return from_measures(measure(points, pose), t_s);
}

ActionFeatures ActionUnitEstimator::from_measures(const Measures& m, double t_s) {
  baseline_.offer(m, t_s);
  const Measures& ref = baseline_.median();
  const Measures& spread = baseline_.spread();
  const double margin = options_.noise_margin;

  // Intensity 0..5 of a movement `delta` (in the measure's units) with full scale `full`:
  // movements within the noise margin of neutral are 0, the rest grows linearly to 5.
  auto score = [](double delta, double dead, double full) { return std::clamp(5.0 * (delta - dead) / full, 0.0, 5.0); };
  auto rise = [&](Measure k, const char* au) { return score(m[k] - ref[k], margin * spread[k], scale(au)); };
  auto fall = [&](Measure k, const char* au) { return score(ref[k] - m[k], margin * spread[k], scale(au)); };
  // Relative change of a ratio measure, for the eye aspect and the lip thickness, whose
  // neutral value differs a lot between people.
  auto relative = [&](Measure k, double sign, const char* au) {
    if (!(ref[k] > 1e-9)) return 0.0;
    return score(sign * (m[k] - ref[k]) / ref[k], margin * spread[k] / ref[k], scale(au));
  };

  std::array<double, kIntensityCount> r{};
  enum : std::size_t {
    AU01,
    AU02,
    AU04,
    AU05,
    AU06,
    AU07,
    AU09,
    AU10,
    AU12,
    AU14,
    AU15,
    AU17,
    AU20,
    AU23,
    AU25,
    AU26,
    AU45
  };

  r[AU01] = rise(inner_brow_height, "AU01");
  r[AU02] = rise(outer_brow_height, "AU02");
  r[AU04] = 0.5 * fall(brow_gap, "AU04") + 0.5 * fall(brow_height, "AU04");
  r[AU25] =
      score(m[inner_aperture] - std::min(ref[inner_aperture], 0.03), margin * spread[inner_aperture], scale("AU25"));
  r[AU26] = rise(chin_drop, "AU26");
  const double parted = std::min(1.0, r[AU25]);  // 0 closed .. 1 from intensity 1 on

  // The eyes: closing (EAR falling) is a blink from 30 % closure on, lid tightening below it.
  const double closure = ref[eye_aspect] > 1e-9 ? (ref[eye_aspect] - m[eye_aspect]) / ref[eye_aspect] : 0.0;
  r[AU45] = score(closure - 0.3, margin * spread[eye_aspect] / std::max(ref[eye_aspect], 1e-9), scale("AU45"));
  r[AU05] = relative(eye_aspect, +1.0, "AU05");
  const bool blinking = r[AU45] >= options_.presence_threshold;
  r[AU07] = blinking ? 0.0 : relative(eye_aspect, -1.0, "AU07");
  r[AU06] = fall(lid_to_corner, "AU06");
  r[AU09] = fall(nose_wing, "AU09");
  r[AU10] = fall(upper_lip, "AU10");

  // The mouth corners. A jaw opening pulls the corners down by about a quarter of the chin's
  // drop; that part is not taken as a depressor.
  const double lift = fall(corner_drop, "AU12");
  const double chin_down = std::max(0.0, m[chin_drop] - ref[chin_drop]);
  const double depress =
      score(m[corner_drop] - ref[corner_drop] - 0.25 * chin_down, margin * spread[corner_drop], scale("AU15"));
  const double widen = rise(mouth_width, "AU14");
  // A smile lifts and widens; widening counts towards AU12 only as far as the lift supports it.
  r[AU12] = 0.7 * lift + 0.3 * std::min(widen, 2.0 * lift);
  r[AU15] = depress;
  const double stretch = std::max(0.0, widen - lift);  // widening that no smile explains
  r[AU14] = stretch * (1.0 - parted);                  // dimpler: corners pulled back, lips together
  // Lip stretcher: widened with the lips apart or the corners down.
  r[AU20] = std::max(0.0, rise(mouth_width, "AU20") - lift) * std::max(parted, std::min(1.0, depress));
  r[AU17] = fall(lower_lip, "AU17") * (1.0 - parted);
  r[AU23] = relative(lip_thickness, -1.0, "AU23") * (1.0 - parted);

  ActionFeatures out{};
  const double threshold = options_.presence_threshold;
  for (std::size_t i = 0; i < kIntensityCount; ++i) out[i] = r[i];
  std::size_t c = kIntensityCount;
  for (std::size_t i = 0; i < kIntensityCount; ++i) {
    if (kIntensityAus[i] == "AU45") {
      // AU28 (lip suck) has a presence only: the lips' red almost gone with the mouth closed.
      const bool suck = ref[lip_thickness] > 1e-9 && m[lip_thickness] < scale("AU28") * ref[lip_thickness] &&
                        parted < 1.0 && r[AU26] < threshold;
      out[c++] = suck ? 1.0 : 0.0;
    }
    out[c++] = r[i] >= threshold ? 1.0 : 0.0;
  }
  return out;
}

std::vector<PerSecondSummary::Second> PerSecondSummary::add(double t_s, const ActionFeatures& f) {
  std::vector<Second> closed;
  if (!t0_) t0_ = t_s;
  const auto index = static_cast<long long>(std::floor(std::max(0.0, t_s - *t0_)));
  if (current_ < 0) current_ = index;
  if (index > current_) {
    closed.push_back(close_current());
    // Seconds without a frame in between: zeros, as OpenFace writes for untracked frames.
    for (long long k = current_ + 1; k < index; ++k) {
      Second gap;
      gap.index = k;
      gap.start_s = *t0_ + static_cast<double>(k);
      closed.push_back(gap);
    }
    current_ = index;
  }
  // A frame stamped before the current second (clock step) is counted in the current one.
  for (std::size_t i = 0; i < kFeatureCount; ++i) sum_[i] += f[i];
  ++frames_;
  return closed;
}

std::vector<PerSecondSummary::Second> PerSecondSummary::flush() {
  if (frames_ == 0) return {};
  auto last = close_current();
  return {last};
}

PerSecondSummary::Second PerSecondSummary::close_current() {
  Second s;
  s.index = current_;
  s.start_s = *t0_ + static_cast<double>(current_);
  s.frames = frames_;
  for (std::size_t i = 0; i < kFeatureCount; ++i) s.mean[i] = frames_ > 0 ? sum_[i] / frames_ : 0.0;
  sum_ = {};
  frames_ = 0;
  return s;
}

}  // namespace vita::face_action
