// The geometric estimator on real landmarks: dlib's 68 points of a face in face-api's demo
// photos are the neutral face; each test moves the points a muscle would move, by a known
// fraction of the inter-ocular distance, and checks the AU that movement stands for (and that
// the unrelated ones stay at 0).
#include "face_action_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

using namespace vita::face_action;
using Catch::Matchers::Contains;

namespace {

std::size_t index_of(const std::string& name) {
  const auto& names = feature_names();
  const auto it = std::find(names.begin(), names.end(), name);
  REQUIRE(it != names.end());
  return static_cast<std::size_t>(it - names.begin());
}
double au(const ActionFeatures& f, const std::string& name) { return f[index_of(name)]; }

const Landmarks& neutral() {
  static const Landmarks l = face_action_test::landmarks_of(face_action_test::face_boxes()[1]);
  return l;
}
double iod(const Landmarks& l) { return std::hypot(l[45].x - l[36].x, l[45].y - l[36].y); }

// An estimator that has learnt `face` as neutral over its 1 s span (20 frames).
ActionUnitEstimator trained(const Landmarks& face, EstimatorOptions options = {}) {
  options.baseline_s = 1.0;
  ActionUnitEstimator e(options);
  for (int i = 0; i < 20; ++i) e.estimate(face, {}, i * 0.05);
  return e;
}

// Moves points `idx` by (dx, dy) inter-ocular distances along the neutral face's own axes
// (x from its right eye to its left, y down its nose), as the estimator measures them.
Landmarks moved(Landmarks l, std::initializer_list<std::size_t> idx, double dx, double dy) {
  const auto& n = neutral();
  double rx = 0, ry = 0, lx = 0, ly = 0;
  for (std::size_t i = 36; i < 42; ++i) rx += n[i].x / 6, ry += n[i].y / 6;
  for (std::size_t i = 42; i < 48; ++i) lx += n[i].x / 6, ly += n[i].y / 6;
  const double roll = std::atan2(ly - ry, lx - rx), d = iod(n);
  for (auto i : idx) {
    l[i].x += (std::cos(roll) * dx - std::sin(roll) * dy) * d;
    l[i].y += (std::sin(roll) * dx + std::cos(roll) * dy) * d;
  }
  return l;
}

void check_only(const ActionFeatures& f, std::initializer_list<std::string> active) {
  for (auto au_name : kIntensityAus) {
    const std::string name = std::string(au_name) + "_r";
    if (std::find(active.begin(), active.end(), std::string(au_name)) != active.end()) continue;
    INFO(name);
    CHECK(au(f, name) == Approx(0.0).margin(0.05));
  }
}

}  // namespace

TEST_CASE("the 35 features are OpenFace 2.2's AU columns in its order", "[face_action]") {
  const std::vector<std::string> openface = {"AU01_r", "AU02_r", "AU04_r", "AU05_r", "AU06_r", "AU07_r", "AU09_r",
                                             "AU10_r", "AU12_r", "AU14_r", "AU15_r", "AU17_r", "AU20_r", "AU23_r",
                                             "AU25_r", "AU26_r", "AU45_r", "AU01_c", "AU02_c", "AU04_c", "AU05_c",
                                             "AU06_c", "AU07_c", "AU09_c", "AU10_c", "AU12_c", "AU14_c", "AU15_c",
                                             "AU17_c", "AU20_c", "AU23_c", "AU25_c", "AU26_c", "AU28_c", "AU45_c"};
  CHECK(feature_names() == openface);
  CHECK(feature_names().size() == kFeatureCount);
}

TEST_CASE("the neutral face, moved, turned and scaled, has no action units", "[face_action]") {
  auto e = trained(neutral());
  Landmarks l = neutral();
  const double angle = 0.35, scale = 1.7;  // 20 degrees of roll, a face 1.7 times nearer
  for (auto& p : l) {
    const double x = p.x * scale, y = p.y * scale;
    p = {std::cos(angle) * x - std::sin(angle) * y + 40, std::sin(angle) * x + std::cos(angle) * y - 25};
  }
  const auto f = e.estimate(l, {}, 2.0);
  for (std::size_t i = 0; i < kFeatureCount; ++i) {
    INFO(feature_names()[i]);
    CHECK(f[i] == Approx(0.0).margin(1e-6));
  }
}

TEST_CASE("raised brows are AU01 and AU02, intensity linear in the movement", "[face_action]") {
  auto e = trained(neutral());
  // 0.08 inter-ocular distances against a full scale of 0.10: intensity 4.
  const auto f = e.estimate(moved(neutral(), {17, 18, 19, 20, 21, 22, 23, 24, 25, 26}, 0, -0.08), {}, 2.0);
  CHECK(au(f, "AU01_r") == Approx(4.0).margin(1e-6));
  CHECK(au(f, "AU02_r") == Approx(4.0).margin(1e-6));
  CHECK(au(f, "AU01_c") == 1.0);
  CHECK(au(f, "AU02_c") == 1.0);
  check_only(f, {"AU01", "AU02"});
  const auto half = e.estimate(moved(neutral(), {17, 18, 19, 20, 21, 22, 23, 24, 25, 26}, 0, -0.04), {}, 2.1);
  CHECK(au(half, "AU01_r") == Approx(2.0).margin(1e-6));
  // Only the inner ends up: AU01 without AU02.
  const auto inner = e.estimate(moved(neutral(), {21, 22}, 0, -0.06), {}, 2.2);
  CHECK(au(inner, "AU01_r") == Approx(3.0).margin(1e-6));
  CHECK(au(inner, "AU02_r") == Approx(0.0).margin(1e-6));
}

TEST_CASE("lowered brows drawn together are AU04", "[face_action]") {
  auto e = trained(neutral());
  Landmarks l = moved(neutral(), {17, 18, 19, 20, 21, 22, 23, 24, 25, 26}, 0, 0.05);
  l = moved(l, {21}, 0.02, 0);
  l = moved(l, {22}, -0.02, 0);
  const auto f = e.estimate(l, {}, 2.0);
  CHECK(au(f, "AU04_r") > 2.0);
  CHECK(au(f, "AU04_c") == 1.0);
  CHECK(au(f, "AU01_r") == 0.0);
  CHECK(au(f, "AU02_r") == 0.0);
}

TEST_CASE("lifted and widened mouth corners are AU12, lowered ones AU15", "[face_action]") {
  auto e = trained(neutral());
  Landmarks smile = moved(neutral(), {48}, -0.03, -0.05);
  smile = moved(smile, {54}, 0.03, -0.05);
  const auto f = e.estimate(smile, {}, 2.0);
  // lift 0.05 / 0.08 -> 3.125; widening 0.06 / 0.12 -> 2.5; AU12 = 0.7 lift + 0.3 min(widen, 2 lift).
  CHECK(au(f, "AU12_r") == Approx(0.7 * 3.125 + 0.3 * 2.5).margin(1e-6));
  CHECK(au(f, "AU12_c") == 1.0);
  CHECK(au(f, "AU15_r") == 0.0);
  CHECK(au(f, "AU14_r") == 0.0);  // the widening is the smile's
  CHECK(au(f, "AU06_r") > 0.0);   // the corners came nearer the lower lids (documented confound)

  const auto sad = e.estimate(moved(neutral(), {48, 54}, 0, 0.04), {}, 2.1);
  CHECK(au(sad, "AU15_r") == Approx(5.0 * 0.04 / 0.06).margin(1e-6));
  CHECK(au(sad, "AU12_r") == 0.0);
}

TEST_CASE("an open jaw is AU25 and AU26, lips parted rule out AU17, AU14 and AU23", "[face_action]") {
  auto e = trained(neutral());
  const auto f =
      e.estimate(moved(neutral(), {4, 5, 6, 7, 8, 9, 10, 11, 12, 55, 56, 57, 58, 59, 65, 66, 67}, 0, 0.15), {}, 2.0);
  CHECK(au(f, "AU26_r") == Approx(5.0 * 0.15 / 0.20).margin(1e-6));
  CHECK(au(f, "AU25_r") > 3.0);
  CHECK(au(f, "AU25_c") == 1.0);
  CHECK(au(f, "AU26_c") == 1.0);
  CHECK(au(f, "AU17_r") == 0.0);
  CHECK(au(f, "AU15_r") == 0.0);  // the corners did not move against the jaw
  CHECK(au(f, "AU28_c") == 0.0);
}

TEST_CASE("closed eyes are a blink (AU45), not a lid tightener, wide eyes are AU05", "[face_action]") {
  auto e = trained(neutral());
  Landmarks closed = neutral();
  for (auto [up, low] : {std::pair<std::size_t, std::size_t>{37, 41}, {38, 40}, {43, 47}, {44, 46}})
    closed[up].y = closed[low].y - 0.1 * (closed[low].y - neutral()[up].y);  // 90 % closed
  const auto f = e.estimate(closed, {}, 2.0);
  CHECK(au(f, "AU45_c") == 1.0);
  CHECK(au(f, "AU45_r") > 4.0);
  CHECK(au(f, "AU07_r") == 0.0);
  CHECK(au(f, "AU05_r") == 0.0);

  const auto wide = e.estimate(moved(neutral(), {37, 38, 43, 44}, 0, -0.03), {}, 2.1);
  CHECK(au(wide, "AU05_r") > 1.0);
  CHECK(au(wide, "AU45_r") == 0.0);
}

TEST_CASE("the neutral face is the median of the span, so a smile inside it does not shift it", "[face_action]") {
  EstimatorOptions options;
  options.baseline_s = 1.0;
  ActionUnitEstimator e(options);
  Landmarks smile = moved(neutral(), {48}, -0.03, -0.05);
  smile = moved(smile, {54}, 0.03, -0.05);
  for (int i = 0; i < 20; ++i) e.estimate(i % 3 == 0 ? smile : neutral(), {}, i * 0.05);  // a third smiling
  CHECK_FALSE(e.baseline().ready());
  const auto after_neutral = e.estimate(neutral(), {}, 1.5);
  CHECK(e.baseline().ready());
  CHECK(e.baseline().samples() == 20);
  CHECK(au(after_neutral, "AU12_r") == Approx(0.0).margin(1e-6));
  CHECK(au(e.estimate(smile, {}, 1.6), "AU12_r") > 2.5);
}

TEST_CASE("movements within the noise margin of a jittery neutral face are 0", "[face_action]") {
  EstimatorOptions options;
  options.baseline_s = 1.0;
  ActionUnitEstimator e(options);
  // Brows jitter by +-0.01 inter-ocular distances during the neutral span.
  for (int i = 0; i < 40; ++i)
    e.estimate(moved(neutral(), {17, 18, 19, 20, 21, 22, 23, 24, 25, 26}, 0, (i % 2 ? 0.01 : -0.01)), {}, i * 0.025);
  const auto small = e.estimate(moved(neutral(), {17, 18, 19, 20, 21, 22, 23, 24, 25, 26}, 0, -0.015), {}, 1.5);
  CHECK(au(small, "AU01_r") == 0.0);  // 0.015 < 2 x 1.4826 x 0.01
  const auto big = e.estimate(moved(neutral(), {17, 18, 19, 20, 21, 22, 23, 24, 25, 26}, 0, -0.08), {}, 1.6);
  CHECK(au(big, "AU01_r") > 2.0);
  CHECK(au(big, "AU01_r") < 4.0);  // the margin is taken off
}

TEST_CASE("full_scale changes one AU's gain and refuses unknown AUs", "[face_action]") {
  EstimatorOptions options;
  options.full_scale["AU01"] = 0.05;
  auto e = trained(neutral(), options);
  const auto f = e.estimate(moved(neutral(), {21, 22}, 0, -0.02), {}, 2.0);
  CHECK(au(f, "AU01_r") == Approx(2.0).margin(1e-6));
  EstimatorOptions bad;
  bad.full_scale["AU99"] = 0.1;
  CHECK_THROWS_WITH(ActionUnitEstimator(bad), Contains("AU99"));
}

TEST_CASE("per-second means: presences become fractions, empty seconds are zeros", "[face_action]") {
  PerSecondSummary s;
  ActionFeatures a{}, b{};
  a[0] = 2.0;
  a[17] = 1.0;  // AU01_c
  b[0] = 4.0;
  CHECK(s.add(10.0, a).empty());
  CHECK(s.add(10.5, b).empty());
  auto closed = s.add(11.2, a);
  REQUIRE(closed.size() == 1);
  CHECK(closed[0].index == 0);
  CHECK(closed[0].frames == 2);
  CHECK(closed[0].mean[0] == Approx(3.0));
  CHECK(closed[0].mean[17] == Approx(0.5));
  closed = s.add(13.9, b);  // second 2 had no frame
  REQUIRE(closed.size() == 2);
  CHECK(closed[0].index == 1);
  CHECK(closed[0].mean[0] == Approx(2.0));
  CHECK(closed[1].index == 2);
  CHECK(closed[1].frames == 0);
  CHECK(closed[1].mean[0] == 0.0);
  const auto last = s.flush();
  REQUIRE(last.size() == 1);
  CHECK(last[0].index == 3);
  CHECK(last[0].start_s == Approx(13.0));
  CHECK(s.flush().empty());
}

TEST_CASE("real faces: dlib's landmarks of different people measure plausibly", "[face_action]") {
  for (const auto& box : face_action_test::face_boxes()) {
    INFO("sample" << box.sample << " box " << box.x << "," << box.y);
    const auto m = measure(face_action_test::landmarks_of(box), {});
    CHECK(m[eye_aspect] > 0.1);
    CHECK(m[eye_aspect] < 0.6);
    CHECK(m[mouth_width] > 0.3);
    CHECK(m[mouth_width] < 0.8);
    CHECK(m[chin_drop] > 0.4);
    CHECK(m[brow_height] > 0.0);
  }
}

TEST_CASE("a head pitched down is not an expression when the pose comes with the landmarks", "[face_action]") {
  auto e = trained(neutral());
  // Pitch of 0.4 rad seen from the front: every vertical distance of the face shrinks by cos(0.4).
  Landmarks pitched = neutral();
  const double cy = (neutral()[36].y + neutral()[45].y) / 2, squeeze = std::cos(0.4);
  for (auto& p : pitched) p.y = cy + (p.y - cy) * squeeze;
  const auto without_pose = e.estimate(pitched, {}, 2.0);
  CHECK(au(without_pose, "AU10_r") > 0.5);  // the shorter upper lip reads as a raised one
  HeadPose pose;
  pose.pitch = 0.4;
  pose.known = true;
  const auto with_pose = e.estimate(pitched, pose, 2.1);
  for (auto au_name : kIntensityAus) {
    INFO(au_name);
    // The roll of the neutral face makes the squeeze not exactly vertical in its own axes.
    CHECK(au(with_pose, std::string(au_name) + "_r") < 0.3);
  }
}
