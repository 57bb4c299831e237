// Resampling to 1 s, sliding windows and their labels, and z-normalisation from the training
// windows only.
#include "rupture_support.hpp"

#include <vita_rupture/normalise.hpp>
#include <vita_rupture/windows.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

namespace r = vita::rupture;
using vita::test::TempDir;
using vita::test::rupture::header_line;
using vita::test::rupture::row;

namespace {

// A recording of `seconds` seconds at one row a second, audio feature 0 = the second's
// index, labels 1 in [pos_from, pos_to).
r::Recording ramp(std::size_t seconds, const std::string& subject = "S", long pos_from = -1, long pos_to = -1) {
  r::Recording rec;
  rec.id = subject + "-rec";
  rec.subject = subject;
  rec.audio = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(seconds), 25);
  rec.face = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(seconds), 35);
  for (std::size_t i = 0; i < seconds; ++i) {
    rec.time_s.push_back(static_cast<double>(i) + 0.5);
    rec.audio(static_cast<Eigen::Index>(i), 0) = static_cast<double>(i);
    rec.face(static_cast<Eigen::Index>(i), 0) = static_cast<double>(i) * 2;
    rec.has_audio.push_back(1);
    rec.has_face.push_back(1);
    rec.label.push_back(static_cast<long>(i) >= pos_from && static_cast<long>(i) < pos_to ? 1 : 0);
  }
  return rec;
}

}  // namespace

TEST_CASE("rupture windows: counts for lengths, overlaps and recordings shorter than a window") {
  r::WindowOptions paper;  // 10 s, overlap 3 s: stride 7
  CHECK(paper.stride_s() == 7);
  CHECK(r::window_count(600, paper) == 85);  // starts 0, 7, ..., 588
  CHECK(r::window_count(9, paper) == 0);
  CHECK(r::window_count(0, paper) == 0);
  CHECK(r::window_count(10, paper) == 1);
  CHECK(r::window_count(16, paper) == 1);
  CHECK(r::window_count(17, paper) == 2);
  r::WindowOptions w{5, 0, 1};  // stride 5 dividing nothing in particular
  CHECK(r::window_count(23, w) == 4);
  r::WindowOptions odd{4, 1, 1};  // stride 3 does not divide the length 4
  CHECK(r::window_count(4, odd) == 1);
  CHECK(r::window_count(12, odd) == 3);  // 0-3, 3-6, 6-9; 9-12 would need second 12
  CHECK(r::window_count(13, odd) == 4);
  // Counted against the windows actually made, with their start times.
  for (const auto& [len, options] : std::vector<std::pair<std::size_t, r::WindowOptions>>{
           {600, paper}, {9, paper}, {23, w}, {13, odd}, {31, {10, 9, 1}}, {11, {1, 0, 1}}}) {
    const auto windows = r::make_windows(r::resample(ramp(len)), options);
    REQUIRE(windows.size() == r::window_count(len, options));
    for (std::size_t i = 0; i < windows.size(); ++i) {
      CHECK(windows[i].start_s == Approx(static_cast<double>(i) * options.stride_s()));
      CHECK(windows[i].audio.rows() == options.length_s);
      CHECK(windows[i].audio.cols() == 25);
      CHECK(windows[i].face.rows() == options.length_s);
      CHECK(windows[i].face.cols() == 35);
      // Row t is second start + t.
      CHECK(windows[i].audio(options.length_s - 1, 0) == Approx(windows[i].start_s + options.length_s - 1));
    }
  }
  CHECK_THROWS_WITH((r::WindowOptions{10, 10, 1}.check()), Catch::Contains("overlap"));
  CHECK_THROWS_WITH((r::WindowOptions{0, 0, 1}.check()), Catch::Contains("length"));
  CHECK_THROWS_WITH((r::WindowOptions{10, 3, 11}.check()), Catch::Contains("min_positive"));
  CHECK_THROWS_AS(r::make_windows(r::resample(ramp(20)), r::WindowOptions{10, -1, 1}), std::invalid_argument);
}

TEST_CASE("rupture windows: resampling means the rows of each second, a second is 1 if any row is") {
  TempDir dir;
  // Seconds 3, 4, 5 (gap at 6), 7: several rows in some, the face missing on some rows.
  const std::string text = header_line() + row("P", "3.0", 1, 0.1, 0) + row("P", "3.5", 3, 0.3, 0) +
                           row("P", "3.9", 5, 0.5, 1) +                                  // second 3: mean 3, label 1
                           row("P", "4.2", 10, 9, 0, false) +                            // second 4: face missing
                           row("P", "5.0", 2, 1, 0) + row("P", "5.5", 4, 2, 0, false) +  // face from one row
                           row("P", "7.25", 6, 4, 0) + row("P", "7.5", 0, 5, 0, true, false);  // no audio
  const auto rec = r::load_recording(dir.write("hand.csv", text));
  const r::Seconds s = r::resample(rec);
  CHECK(s.recording == "hand");
  CHECK(s.subject == "P");
  CHECK(s.start_s == 3);
  REQUIRE(s.size() == 5);  // 3, 4, 5, 6, 7
  CHECK(s.covered == std::vector<char>{1, 1, 1, 0, 1});
  CHECK(s.label == std::vector<int>{1, 0, 0, 0, 0});
  CHECK(s.has_audio == std::vector<char>{1, 1, 1, 0, 1});
  CHECK(s.has_face == std::vector<char>{1, 0, 1, 0, 1});
  CHECK(s.audio(0, 0) == Approx(3.0));
  CHECK(s.audio(0, 24) == Approx(27.0));
  CHECK(s.face(0, 0) == Approx(0.3));
  CHECK(s.audio(1, 0) == Approx(10.0));
  CHECK(s.face.row(1).isZero());
  CHECK(s.audio(2, 3) == Approx(6.0));  // (2+3 + 4+3) / 2
  CHECK(s.face(2, 0) == Approx(1.0));   // the one row with a face
  CHECK(s.audio(4, 0) == Approx(6.0));  // the row without audio does not count
  CHECK(s.face(4, 0) == Approx(4.5));
}

TEST_CASE("rupture windows: a window never spans a gap, and is 1 when it holds enough rupture seconds") {
  // 0..11 covered, gap 12..13, 14..30 covered (rows only there).
  r::Recording rec = ramp(31, "G", 15, 17);
  std::vector<std::size_t> keep;
  for (std::size_t i = 0; i < 31; ++i)
    if (i != 12 && i != 13) keep.push_back(i);
  r::Recording cut = rec;
  cut.time_s.clear(), cut.has_audio.clear(), cut.has_face.clear(), cut.label.clear();
  cut.audio.resize(static_cast<Eigen::Index>(keep.size()), 25);
  cut.face.resize(static_cast<Eigen::Index>(keep.size()), 35);
  for (std::size_t k = 0; k < keep.size(); ++k) {
    const auto i = static_cast<Eigen::Index>(keep[k]);
    cut.time_s.push_back(rec.time_s[keep[k]]);
    cut.audio.row(static_cast<Eigen::Index>(k)) = rec.audio.row(i);
    cut.face.row(static_cast<Eigen::Index>(k)) = rec.face.row(i);
    cut.has_audio.push_back(1), cut.has_face.push_back(1), cut.label.push_back(rec.label[keep[k]]);
  }
  const auto windows = r::make_windows(r::resample(cut), r::WindowOptions{5, 2, 1});  // stride 3
  // Run 0..11 (12 s): starts 0, 3, 6; run 14..30 (17 s): starts 14, 17, 20, 23, 26.
  std::vector<double> starts;
  std::vector<int> labels;
  for (const auto& w : windows) starts.push_back(w.start_s), labels.push_back(w.label);
  CHECK(starts == std::vector<double>{0, 3, 6, 14, 17, 20, 23, 26});
  // Rupture seconds 15 and 16 lie in the window 14-18 only (17-21 starts after them).
  CHECK(labels == std::vector<int>{0, 0, 0, 1, 0, 0, 0, 0});
  const auto strict = r::make_windows(r::resample(cut), r::WindowOptions{5, 4, 2});  // stride 1, 2 s needed
  for (const auto& w : strict) {
    const int inside = (w.start_s <= 15 && 15 < w.start_s + 5) + (w.start_s <= 16 && 16 < w.start_s + 5);
    CHECK(w.label == (inside >= 2 ? 1 : 0));
  }
  CHECK(windows[3].subject == "G");
  CHECK(windows[3].recording == "G-rec");
}

TEST_CASE("rupture windows: a modality missing in part of a window is filled from its nearest second") {
  r::Recording rec = ramp(10);
  for (std::size_t i : {0u, 1u, 5u, 6u}) rec.has_face[i] = 0, rec.face.row(static_cast<Eigen::Index>(i)).setZero();
  const auto w = r::make_windows(r::resample(rec), r::WindowOptions{10, 0, 1});
  REQUIRE(w.size() == 1);
  CHECK(w[0].has_face);
  CHECK(w[0].has_audio);
  // Seconds 0, 1 take second 2's face; 5 takes 4's, 6 takes 7's (the nearest ones).
  CHECK(w[0].face(0, 0) == Approx(4));
  CHECK(w[0].face(1, 0) == Approx(4));
  CHECK(w[0].face(5, 0) == Approx(8));
  CHECK(w[0].face(6, 0) == Approx(14));
  CHECK(w[0].face(9, 0) == Approx(18));
  // Fewer than half the seconds with a face: the window has none.
  for (std::size_t i : {2u, 3u, 4u, 7u}) rec.has_face[i] = 0;
  const auto lost = r::make_windows(r::resample(rec), r::WindowOptions{10, 0, 1});
  CHECK_FALSE(lost[0].has_face);
  CHECK(lost[0].face.isZero());
  CHECK(lost[0].has_audio);
}

TEST_CASE("rupture z-norm: statistics come from the training windows only and apply to all") {
  std::vector<r::Window> windows;
  for (int i = 0; i < 6; ++i) {
    r::Window w;
    w.audio = Eigen::MatrixXd::Constant(10, 25, i < 4 ? i : 1000.0 * i);  // 4 train, 2 test outliers
    w.face = Eigen::MatrixXd::Constant(10, 35, 3.0);                      // constant: sd 0
    w.audio(0, 1) = 7;
    windows.push_back(w);
  }
  windows[1].has_face = false;
  windows[1].face.setConstant(-50);  // must not count
  const std::vector<std::size_t> train = {0, 1, 2, 3};
  const r::ZStats stats = r::fit_zstats(windows, train);
  // Feature 0 over the 40 training seconds: values 0,1,2,3 ten times each.
  CHECK(stats.audio_mean(0) == Approx(1.5));
  CHECK(stats.audio_sd(0) == Approx(std::sqrt(1.25)));  // population sd
  CHECK(stats.face_mean(0) == Approx(3.0));
  CHECK(stats.face_sd(0) == Approx(1.0));  // sd 0 becomes 1
  auto normalised = windows;
  r::apply_zstats(stats, normalised);
  CHECK(normalised[0].audio(5, 0) == Approx(-1.5 / std::sqrt(1.25)));
  CHECK(normalised[5].audio(5, 0) == Approx((5000 - 1.5) / std::sqrt(1.25)));  // test data: training stats
  CHECK(normalised[2].face.isZero());
  CHECK(normalised[1].face.isZero());  // missing stays at the training mean
  // Statistics from another training set differ: the test windows never leak into them.
  const r::ZStats with_test = r::fit_zstats(windows, {0, 1, 2, 3, 4, 5});
  CHECK(with_test.audio_mean(0) != Approx(stats.audio_mean(0)));
  CHECK_THROWS_AS(r::fit_zstats(windows, {}), std::invalid_argument);
  CHECK_THROWS_AS(r::fit_zstats(windows, {9}), std::invalid_argument);
}

TEST_CASE("rupture windows: the sequences a model trains on, per modality or concatenated") {
  auto windows = r::make_windows(r::resample(ramp(30)), r::WindowOptions{10, 3, 1});
  REQUIRE(windows.size() == 3);
  const auto audio = r::sequences(windows, {2, 0}, r::Inputs::audio);
  const auto face = r::sequences(windows, {2, 0}, r::Inputs::face);
  const auto both = r::sequences(windows, {2, 0}, r::Inputs::both);
  REQUIRE(audio.size() == 2);
  CHECK(audio[0].rows() == 10);
  CHECK(audio[0].cols() == 25);
  CHECK(face[0].cols() == 35);
  CHECK(both[0].cols() == 60);
  CHECK(audio[0](0, 0) == Approx(14));  // window 2 starts at second 14
  CHECK(audio[1](9, 0) == Approx(9));
  CHECK(both[0].leftCols(25) == audio[0]);
  CHECK(both[1].rightCols(35) == face[1]);
  CHECK_THROWS_AS(r::sequences(windows, {3}, r::Inputs::audio), std::out_of_range);
}
