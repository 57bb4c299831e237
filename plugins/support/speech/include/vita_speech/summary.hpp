// Summaries of the eGeMAPS LLD contours (egemaps.hpp):
//   - per second of audio, for the interaction-rupture detector, whose model (as in the original
//     VITA) reads the 25 LLDs resampled to 1 s steps, in 10 s windows;
//   - per coachee turn, openSMILE-style functionals (eGeMAPS' arithmetic means, coefficients of
//     variation, percentiles and voiced/unvoiced segment statistics) for records and policies.
#pragma once

#include <vita_speech/egemaps.hpp>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace vita::speech {

// One second of frames: frames whose frameTime lies in [second, second + 1).
struct SecondSummary {
  std::int64_t second = 0;
  int frames = 0;
  int voiced = 0;
  LldVector mean{};         // over every frame of the second (the 1 s resampling of the contour)
  LldVector voiced_mean{};  // over voiced frames (0 without any); used for the voiced-only columns
  LldVector stddev{};       // population standard deviation over every frame
};

// Collects frames in order and completes a second when a frame of a later second arrives.
class SecondSummarizer {
 public:
  void add(const LldFrame& frame, std::vector<SecondSummary>& out);
  // The last, possibly partial, second (nothing if it has no frames).
  void finish(std::vector<SecondSummary>& out);

 private:
  void close(std::vector<SecondSummary>& out);
  std::int64_t second_ = -1;
  int frames_ = 0, voiced_ = 0;
  LldVector sum_{}, sum_sq_{}, voiced_sum_{};
};

// The names and values a SecondSummary is published with (detector.speech_features `seconds`):
// t_s, frames, voiced_fraction, the 25 LLD names (means over all frames), "<name>_voicedMean"
// for the voiced-only columns, and "<name>_stddev" for all 25.
const std::vector<std::string>& second_feature_names();
std::vector<double> second_feature_values(const SecondSummary& s);

// Functionals over the frames of one turn (frames whose 20 ms frame centre lies in
// [start_s, end_s]). Names follow openSMILE's functional naming, e.g.
// "F0semitoneFrom27.5Hz_sma3nz_amean", "Loudness_sma3_percentile50.0", "VoicedSegmentsPerSec".
struct TurnSummary {
  double start_s = 0, end_s = 0;
  int frames = 0, voiced = 0;
  std::vector<std::pair<std::string, double>> features;
  double value(const std::string& name) const;  // throws std::out_of_range for an unknown name
};
TurnSummary summarise_turn(const std::vector<LldFrame>& frames, double start_s, double end_s);

// Percentile p in [0, 100] of `values` by linear interpolation between order statistics
// (sorts in place); 0 for an empty vector.
double percentile(std::vector<double>& values, double p);

}  // namespace vita::speech
