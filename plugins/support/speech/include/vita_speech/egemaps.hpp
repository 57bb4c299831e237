// The 25 low-level descriptors (LLDs) of openSMILE's eGeMAPSv02 set, per 10 ms frame, written
// from the published definitions (docs/speech-features.md compares them one by one).
//
// Input is 16 kHz mono audio in [-1, 1] (detector.speech_features resamples other rates).
// Frame k starts at sample 160 k, as openSMILE's framers do (`frameCenterSpecial = left`),
// and is analysed three ways:
//   - a 20 ms Hamming frame (320 samples, FFT 512): loudness, alpha ratio, Hammarberg index,
//     spectral slopes, spectral flux, MFCC 1-4 and the LPC formants (F1-F3 and bandwidths);
//   - a 60 ms Gaussian frame (960 samples, sigma 0.4, FFT 1024): F0 by sub-harmonic summation,
//     the energy gate, HNR from the autocorrelation, and the harmonic levels (H1-H2, H1-A3 and
//     the formant amplitudes relative to F0);
//   - the raw waveform of that 60 ms span: pitch periods for jitter and shimmer.
// Then each descriptor is smoothed over three frames (sma3; sma3nz for the voiced-only ones),
// so frame k is final once frame k+1 has been analysed.
#pragma once

#include <array>
#include <complex>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace vita::speech {

inline constexpr int kRate = 16000;
inline constexpr int kHop = 160;         // 10 ms
inline constexpr int kShortFrame = 320;  // 20 ms, Hamming
inline constexpr int kLongFrame = 960;   // 60 ms, Gaussian

// The LLD columns in the order openSMILE's eGeMAPSv02 LLD CSV writes them.
enum Lld : int {
  loudness,
  alpha_ratio,
  hammarberg_index,
  slope_0_500,
  slope_500_1500,
  spectral_flux,
  mfcc1,
  mfcc2,
  mfcc3,
  mfcc4,
  f0_semitone,
  jitter_local,
  shimmer_local_db,
  hnr_db,
  h1_h2,
  h1_a3,
  f1_frequency,
  f1_bandwidth,
  f1_amplitude,
  f2_frequency,
  f2_bandwidth,
  f2_amplitude,
  f3_frequency,
  f3_bandwidth,
  f3_amplitude,
  kLldCount
};

using LldVector = std::array<double, kLldCount>;

// openSMILE's column names, e.g. "Loudness_sma3", "F0semitoneFrom27.5Hz_sma3nz".
const std::array<std::string, kLldCount>& lld_names();
// True for the `_sma3nz` columns: smoothed over non-zero values only, and (except the formant
// frequencies and bandwidths) zero or -201 in unvoiced frames.
bool smoothed_nonzero(int lld);
// True for the columns that only voiced frames carry (F0, jitter, shimmer, HNR, harmonic and
// formant levels): the summaries average these over voiced frames.
bool voiced_only(int lld);

// The value openSMILE gives the formant amplitudes of an unvoiced frame.
inline constexpr double kUnvoicedLogRel = -201.0;

// 12 log2(F0 / 27.5 Hz); F0 in (0, 29.136] Hz gives 1 (as openSMILE); 0 for F0 <= 0.
double semitones_from_27_5(double f0_hz);

// Pitch periods found in a stretch of waveform, guided by an F0 estimate.
struct Periods {
  std::vector<double> lengths;     // samples, with sub-sample precision
  std::vector<double> amplitudes;  // peak-to-peak amplitude of each period
};
// Period boundaries at the waveform's main peak of each period, each searched within +-10% of
// the previous period's length from the last boundary; a candidate period whose normalised
// cross-correlation with the one before is below 0.5 ends the run.
Periods find_periods(const float* x, std::size_t n, double f0_hz, int rate);
// Mean absolute difference of consecutive periods over the mean period (capped at 1); -1 when
// fewer than two periods were found.
double local_jitter(const Periods& p);
// 20 log10(1 + s), s = mean absolute difference of consecutive peak-to-peak amplitudes over
// their mean (capped at 1); -1 when fewer than two periods were found.
double local_shimmer_db(const Periods& p);
// HNR from an autocorrelation: a = acf[0], b = the local maximum of acf nearest lag
// rate / f0; 10 log10(b / (a - b)), the ratio clamped to [1e-9, 1e11] (-90 .. +110 dB).
double hnr_from_acf(const std::vector<double>& acf, double f0_hz, int rate);

struct LldFrame {
  std::int64_t index = 0;  // frame k starts at sample 160 k of the 16 kHz stream
  double t_s = 0;          // index * 0.010 (openSMILE's frameTime)
  LldVector values{};      // smoothed (what openSMILE's LLD CSV holds)
  LldVector raw{};         // before smoothing
  double f0_hz = 0;        // unsmoothed F0, 0 when unvoiced
  bool voiced = false;
};

struct ExtractorOptions {
  // Voicing: the F0 candidate's autocorrelation (corrected for the window) must reach this.
  double voicing_threshold = 0.45;
  double min_f0_hz = 55.0;
  double max_f0_hz = 1000.0;
  // RMS of the Gaussian-windowed 60 ms frame (full scale 1) below which a frame is unvoiced.
  double energy_gate = 0.001;
  // LPC roots with a wider bandwidth are not taken as formants; 0 keeps every root in
  // 50-5450 Hz, as openSMILE does, where a broad pole that models the spectral tilt can take
  // the place of F2 or F3 (docs/speech-features.md).
  double formant_max_bandwidth_hz = 0;
};

// Streaming extractor: feed 16 kHz samples in chunks of any size; frames come out in order,
// the same whatever the chunking.
class LldExtractor {
 public:
  explicit LldExtractor(ExtractorOptions options = {});
  ~LldExtractor();
  LldExtractor(LldExtractor&&) noexcept;
  LldExtractor& operator=(LldExtractor&&) noexcept;

  // Appends every frame that the new samples complete (one frame later than its analysis,
  // for the smoothing).
  void process(const float* samples, std::size_t n, std::vector<LldFrame>& out);
  // End of stream: the last analysed frame comes out, smoothed with its edge repeated.
  void finish(std::vector<LldFrame>& out);
  // Samples seen so far.
  std::int64_t samples_seen() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The whole signal at once (tests, tools).
std::vector<LldFrame> extract(const std::vector<float>& samples_16k, ExtractorOptions options = {});

}  // namespace vita::speech
