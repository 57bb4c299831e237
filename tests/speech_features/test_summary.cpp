// Per-second and per-turn summaries of the LLD contours (vita_speech/summary.hpp).
#include "signals.hpp"

#include <vita_speech/summary.hpp>

#include <catch2/catch.hpp>

using namespace vita::speech;

namespace {

// Frames with chosen values: column c of frame k is k * 0.1 + c, voiced where `voiced(k)`.
template <typename Voiced>
std::vector<LldFrame> made_frames(int count, Voiced voiced) {
  std::vector<LldFrame> frames;
  for (int k = 0; k < count; ++k) {
    LldFrame f;
    f.index = k;
    f.t_s = 0.01 * k;
    f.voiced = voiced(k);
    for (int c = 0; c < kLldCount; ++c) {
      const double v = k * 0.1 + c;
      f.values[static_cast<std::size_t>(c)] = (smoothed_nonzero(c) && voiced_only(c) && !f.voiced) ? 0.0 : v;
    }
    f.raw = f.values;
    frames.push_back(f);
  }
  return frames;
}

}  // namespace

TEST_CASE("per-second summaries: one per second of frames, means over that second", "[speech_features][summary]") {
  const auto frames = made_frames(250, [](int k) { return k % 2 == 0; });
  SecondSummarizer s;
  std::vector<SecondSummary> out;
  for (const auto& f : frames) s.add(f, out);
  REQUIRE(out.size() == 2);  // the third second is still open
  s.finish(out);
  REQUIRE(out.size() == 3);
  CHECK(out[0].second == 0);
  CHECK(out[0].frames == 100);
  CHECK(out[0].voiced == 50);
  CHECK(out[2].frames == 50);
  // Frames 0..99: column 0 is k * 0.1, mean 4.95; its standard deviation is that of 0..9.9.
  CHECK(out[0].mean[loudness] == Approx(4.95));
  CHECK(out[0].stddev[loudness] == Approx(0.1 * std::sqrt((100.0 * 100.0 - 1.0) / 12.0)));
  // Voiced-only column: the voiced frames are the even ones, mean of k * 0.1 + 13 over them.
  CHECK(out[0].voiced_mean[hnr_db] == Approx(4.9 + 13.0));
  CHECK(out[0].mean[hnr_db] == Approx((4.9 + 13.0) / 2.0));  // zeros in unvoiced frames count here
  CHECK(out[1].mean[loudness] == Approx(14.95));

  const auto& names = second_feature_names();
  const auto values = second_feature_values(out[0]);
  REQUIRE(names.size() == values.size());
  CHECK(names.size() == 3 + 25 + 9 + 25);
  CHECK(names[0] == "t_s");
  CHECK(names[3] == "Loudness_sma3");
  CHECK(values[2] == Approx(0.5));  // voiced_fraction
  CHECK(values[3] == Approx(4.95));
  CHECK(std::find(names.begin(), names.end(), "HNRdBACF_sma3nz_voicedMean") != names.end());
  CHECK(std::find(names.begin(), names.end(), "F1frequency_sma3nz_voicedMean") == names.end());
}

TEST_CASE("turn summaries: functionals over the turn's frames, voiced-only columns over voiced frames",
          "[speech_features][summary]") {
  // 2 s of frames; voiced in three runs: 0.50-0.79, 1.00-1.19 and 1.50-1.59 s.
  auto voiced = [](int k) { return (k >= 50 && k < 80) || (k >= 100 && k < 120) || (k >= 150 && k < 160); };
  const auto frames = made_frames(200, voiced);
  // The turn: frame centres (t + 10 ms) in [0.4, 1.7] s, i.e. frames 39..169.
  const auto t = summarise_turn(frames, 0.4, 1.7);
  CHECK(t.frames == 131);
  CHECK(t.voiced == 60);
  CHECK(t.value("duration_s") == Approx(1.3));
  CHECK(t.value("voicedFraction") == Approx(60.0 / 131.0));
  CHECK(t.value("VoicedSegmentsPerSec") == Approx(3.0 / 1.3));
  CHECK(t.value("MeanVoicedSegmentLengthSec") == Approx(0.2));
  // Unvoiced runs inside the turn: 39..49 (0.11 s), 80..99 (0.2), 120..149 (0.3), 160..169 (0.1).
  CHECK(t.value("MeanUnvoicedSegmentLength") == Approx((0.11 + 0.2 + 0.3 + 0.1) / 4.0));
  // Loudness over every frame of the turn: k * 0.1 for k = 39..169.
  CHECK(t.value("Loudness_sma3_amean") == Approx(10.4));
  CHECK(t.value("Loudness_sma3_percentile50.0") == Approx(10.4));
  CHECK(t.value("Loudness_sma3_pctlrange0-2") == Approx(0.1 * 0.6 * 130.0));
  // F0 over voiced frames only: k in {50..79, 100..119, 150..159}, value k * 0.1 + 10.
  double sum = 0;
  for (int k = 39; k <= 169; ++k)
    if (voiced(k)) sum += k * 0.1 + 10.0;
  CHECK(t.value("F0semitoneFrom27.5Hz_sma3nz_amean") == Approx(sum / 60.0));
  CHECK(t.value("F0semitoneFrom27.5Hz_sma3nz_stddevNorm") > 0.0);
  // Formant frequencies are summarised over voiced frames too (openSMILE's formantsNz).
  double f1 = 0;
  for (int k = 39; k <= 169; ++k)
    if (voiced(k)) f1 += k * 0.1 + static_cast<double>(f1_frequency);
  CHECK(t.value("F1frequency_sma3nz_amean") == Approx(f1 / 60.0));
  CHECK_THROWS_AS(t.value("no_such_feature"), std::out_of_range);
}

TEST_CASE("percentiles interpolate between order statistics", "[speech_features][summary]") {
  std::vector<double> v = {5, 1, 4, 2, 3};
  CHECK(percentile(v, 0) == 1.0);
  CHECK(percentile(v, 50) == 3.0);
  CHECK(percentile(v, 80) == Approx(4.2));
  CHECK(percentile(v, 100) == 5.0);
  std::vector<double> empty;
  CHECK(percentile(empty, 50) == 0.0);
}
