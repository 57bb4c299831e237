// Sample-rate conversion by a rational factor with a polyphase bank of Kaiser-windowed sinc
// filters. Streams: feed chunks of any size, and `flush()` at the end, and the output is
// exactly ceil(N * out_rate / in_rate) frames for N input frames, whatever the chunking, and
// identical sample for sample to converting the whole signal at once.
//
// Output frame k sits at input time k * in_rate / out_rate (no delay): each output needs
// `latency_frames()` input frames beyond its own position, so a stream's output lags its input
// by that much until `flush()` pads the end with silence.
#pragma once

#include <cstdint>
#include <vector>

namespace vita::audio {

struct ResamplerOptions {
  // Zero crossings of the sinc kept on each side, at the lower of the two rates: the filter
  // length in output quality (16: stop band below -80 dB, about 1 ms of latency at 16 kHz).
  int zero_crossings = 16;
  // Pass band edge as a fraction of the lower rate's Nyquist frequency (a 16 kHz output keeps
  // 0..7.2 kHz flat); the band above, up to Nyquist, is the transition.
  double cutoff = 0.9;
  double kaiser_beta = 8.0;
};

class Resampler {
 public:
  // Throws std::invalid_argument for non-positive rates or channels, or a ratio whose
  // filter bank would be unreasonably large (rates whose gcd is tiny, e.g. 44101 -> 16000).
  Resampler(int in_rate, int out_rate, int channels, ResamplerOptions options = {});

  int in_rate() const { return in_rate_; }
  int out_rate() const { return out_rate_; }
  int channels() const { return channels_; }
  bool passthrough() const { return up_ == down_; }
  int latency_frames() const { return taps_ / 2; }

  // Appends the output frames that `frames` more interleaved input frames make available.
  void process(const float* interleaved, std::size_t frames, std::vector<float>& out);
  // Ends the stream: appends the remaining output frames. The resampler then starts afresh.
  void flush(std::vector<float>& out);
  void reset();

  // Output frames for `input_frames` input frames of a whole stream.
  std::int64_t output_frames_for(std::int64_t input_frames) const;

 private:
  void produce(std::vector<float>& out, std::int64_t available_end);

  int in_rate_, out_rate_, channels_;
  std::int64_t up_ = 1, down_ = 1;  // out = in * up / down
  int taps_ = 0;                    // per phase, even
  std::vector<float> bank_;         // up_ phases x taps_
  std::vector<float> history_;      // interleaved input from frame `history_start_` on
  std::int64_t history_start_ = 0;  // absolute input frame of history_[0] (negative: leading zeros)
  std::int64_t received_ = 0;       // input frames seen
  std::int64_t next_out_ = 0;       // next output frame to produce
};

}  // namespace vita::audio
