#include <vita_audio/resampler.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace vita::audio {

namespace {

// Modified Bessel function of the first kind, order 0 (power series), for the Kaiser window.
double bessel_i0(double x) {
  double sum = 1.0, term = 1.0;
  const double q = x * x / 4.0;
  for (int k = 1; k < 200 && term > sum * 1e-17; ++k) {
    term *= q / (static_cast<double>(k) * static_cast<double>(k));
    sum += term;
  }
  return sum;
}

constexpr double kPi = 3.14159265358979323846;
// A bank above this many coefficients means the rates share almost no factor; such a ratio
// is better served by resampling to a rounder rate first than by a table of many MB.
constexpr std::int64_t kMaxBankSize = std::int64_t{1} << 20;  // 4 MB of floats

}  // namespace

Resampler::Resampler(int in_rate, int out_rate, int channels, ResamplerOptions options)
    : in_rate_(in_rate), out_rate_(out_rate), channels_(channels) {
  if (in_rate <= 0 || out_rate <= 0) {
    throw std::invalid_argument("resampler: rates must be positive, got " + std::to_string(in_rate) + " -> " +
                                std::to_string(out_rate));
  }
  if (channels <= 0) throw std::invalid_argument("resampler: channels must be positive");
  if (options.zero_crossings < 2 || options.cutoff <= 0 || options.cutoff > 1) {
    throw std::invalid_argument("resampler: zero_crossings >= 2 and cutoff in (0, 1] required");
  }
  const std::int64_t g = std::gcd(in_rate, out_rate);
  up_ = out_rate / g;
  down_ = in_rate / g;
  if (passthrough()) {
    taps_ = 0;
    return;
  }
  // Cutoff relative to the input's Nyquist frequency: below both Nyquist frequencies.
  const double c = options.cutoff * std::min(1.0, static_cast<double>(up_) / static_cast<double>(down_));
  const double half_width = options.zero_crossings / c;  // in input frames
  taps_ = 2 * static_cast<int>(std::ceil(half_width));
  if (up_ * taps_ > kMaxBankSize) {
    throw std::invalid_argument("resampler: the ratio " + std::to_string(in_rate) + " -> " + std::to_string(out_rate) +
                                " needs a filter bank of " + std::to_string(up_ * taps_) +
                                " coefficients; resample to a rate with a larger "
                                "common factor first");
  }
  bank_.assign(static_cast<std::size_t>(up_ * taps_), 0.0f);
  const double i0_beta = bessel_i0(options.kaiser_beta);
  for (std::int64_t p = 0; p < up_; ++p) {
    // Tap i multiplies input frame floor(t) - taps/2 + 1 + i, at distance d from t.
    double sum = 0.0;
    std::vector<double> phase(static_cast<std::size_t>(taps_));
    for (int i = 0; i < taps_; ++i) {
      const double d = static_cast<double>(p) / static_cast<double>(up_) + taps_ / 2 - 1 - i;
      double h = 0.0;
      if (std::abs(d) < half_width) {
        const double x = c * d;
        const double sinc = x == 0.0 ? 1.0 : std::sin(kPi * x) / (kPi * x);
        const double r = d / half_width;
        h = c * sinc * bessel_i0(options.kaiser_beta * std::sqrt(1.0 - r * r)) / i0_beta;
      }
      phase[static_cast<std::size_t>(i)] = h;
      sum += h;
    }
    // Each phase sums to exactly 1, so a constant passes unchanged whatever the phase.
    for (int i = 0; i < taps_; ++i) {
      bank_[static_cast<std::size_t>(p * taps_ + i)] = static_cast<float>(phase[static_cast<std::size_t>(i)] / sum);
    }
  }
  reset();
}

void Resampler::reset() {
  received_ = 0;
  next_out_ = 0;
  history_start_ = -taps_;
  history_.assign(static_cast<std::size_t>(taps_ * channels_), 0.0f);
}

std::int64_t Resampler::output_frames_for(std::int64_t input_frames) const {
  return (input_frames * up_ + down_ - 1) / down_;
}

void Resampler::process(const float* interleaved, std::size_t frames, std::vector<float>& out) {
  if (passthrough()) {
    out.insert(out.end(), interleaved, interleaved + frames * static_cast<std::size_t>(channels_));
    received_ += static_cast<std::int64_t>(frames);
    return;
  }
  history_.insert(history_.end(), interleaved, interleaved + frames * static_cast<std::size_t>(channels_));
  received_ += static_cast<std::int64_t>(frames);
  produce(out, received_);
}

void Resampler::flush(std::vector<float>& out) {
  if (!passthrough()) {
    // Silence after the end, enough for the last output's filter to be complete.
    const std::int64_t total = output_frames_for(received_);
    const std::int64_t last_needed = ((total - 1) * down_) / up_ + taps_ / 2 + 1;
    const std::int64_t have = history_start_ + static_cast<std::int64_t>(history_.size()) / channels_;
    if (last_needed > have)
      history_.resize(history_.size() + static_cast<std::size_t>((last_needed - have) * channels_), 0.0f);
    std::vector<float> tail;
    const std::int64_t before = next_out_;
    produce(tail, last_needed);
    const std::int64_t keep = std::max<std::int64_t>(0, total - before);
    tail.resize(static_cast<std::size_t>(
        std::min<std::int64_t>(keep, static_cast<std::int64_t>(tail.size()) / channels_) * channels_));
    out.insert(out.end(), tail.begin(), tail.end());
  }
  reset();
}

void Resampler::produce(std::vector<float>& out, std::int64_t available_end) {
  const std::size_t ch = static_cast<std::size_t>(channels_);
  const std::int64_t half = taps_ / 2;
  for (;;) {
    const std::int64_t pos = next_out_ * down_;
    const std::int64_t ip = pos / up_;
    const std::int64_t phase = pos % up_;
    const std::int64_t first = ip - half + 1;  // first input frame used
    if (ip + half >= available_end) break;     // the last tap's frame has not arrived
    const float* h = bank_.data() + phase * taps_;
    const float* x = history_.data() + static_cast<std::size_t>(first - history_start_) * ch;
    for (std::size_t c = 0; c < ch; ++c) {
      float acc = 0.0f;
      for (int i = 0; i < taps_; ++i) acc += h[i] * x[static_cast<std::size_t>(i) * ch + c];
      out.push_back(acc);
    }
    ++next_out_;
  }
  // Drop history no later output needs.
  const std::int64_t next_first = (next_out_ * down_) / up_ - half + 1;
  if (next_first > history_start_) {
    const std::int64_t drop =
        std::min<std::int64_t>(next_first - history_start_, static_cast<std::int64_t>(history_.size() / ch));
    history_.erase(history_.begin(), history_.begin() + static_cast<std::ptrdiff_t>(drop * channels_));
    history_start_ += drop;
  }
}

}  // namespace vita::audio
