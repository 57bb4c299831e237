// Synthetic test signals with known answers for the speech-feature tests.
#pragma once

#include <cmath>
#include <random>
#include <vector>

namespace speech_test {

constexpr double kPi = 3.14159265358979323846;
constexpr int kRate = 16000;

inline std::vector<float> tone(double hz, double seconds, double amplitude, int rate = kRate) {
  std::vector<float> s(static_cast<std::size_t>(std::lround(seconds * rate)));
  for (std::size_t i = 0; i < s.size(); ++i)
    s[i] = static_cast<float>(amplitude * std::sin(2.0 * kPi * hz * static_cast<double>(i) / rate));
  return s;
}

// openSMILE's documented test vector (docs: formats.md 1.7): harmonics k = 1..10 of 200 Hz
// with amplitudes 0.5 / k, times 0.5, truncated to 16-bit values.
inline std::vector<float> harm200() {
  std::vector<float> s(16000);
  for (std::size_t n = 0; n < s.size(); ++n) {
    double v = 0;
    for (int k = 1; k <= 10; ++k) v += (0.5 / k) * std::sin(2.0 * kPi * 200.0 * k * static_cast<double>(n) / 16000.0);
    s[n] = static_cast<float>(std::trunc(32767.0 * 0.5 * v) / 32768.0);
  }
  return s;
}

inline std::vector<float> white_noise(double seconds, double rms, unsigned seed = 11) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> d(0.0, rms);
  std::vector<float> s(static_cast<std::size_t>(std::lround(seconds * kRate)));
  for (auto& x : s) x = static_cast<float>(d(gen));
  return s;
}

// A train of smooth pulses (Gaussian, sigma 1.5 samples) placed at fractional sample times,
// with each period and each amplitude perturbed by uniform random factors in [-j, j] and
// [-a, a]. The periods and amplitudes actually used are returned, so the expected jitter and
// shimmer come from the signal itself.
struct PulseTrain {
  std::vector<float> samples;
  std::vector<double> periods, amplitudes;
};
inline PulseTrain pulse_train(double f0, double seconds, double jitter, double shimmer, unsigned seed = 5) {
  std::mt19937 gen(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  PulseTrain p;
  p.samples.assign(static_cast<std::size_t>(std::lround(seconds * kRate)), 0.0f);
  const double period = kRate / f0;
  for (double t = 10.0; t < static_cast<double>(p.samples.size()) - 10.0;) {
    const double amp = 0.3 * (1.0 + shimmer * u(gen));
    p.amplitudes.push_back(amp);
    const auto centre = static_cast<long>(std::lround(t));
    for (long n = centre - 8; n <= centre + 8; ++n) {
      const double z = (static_cast<double>(n) - t) / 1.5;
      p.samples[static_cast<std::size_t>(n)] += static_cast<float>(amp * std::exp(-0.5 * z * z));
    }
    const double next = period * (1.0 + jitter * u(gen));
    p.periods.push_back(next);
    t += next;
  }
  p.periods.pop_back();  // the last one ends past the signal
  return p;
}

// Mean absolute difference of consecutive values over their mean (local jitter / shimmer).
inline double local_perturbation(const std::vector<double>& v) {
  double d = 0, m = 0;
  for (std::size_t i = 1; i < v.size(); ++i) d += std::abs(v[i] - v[i - 1]);
  for (double x : v) m += x;
  return (d / static_cast<double>(v.size() - 1)) / (m / static_cast<double>(v.size()));
}

// Source-filter vowel: an impulse train at f0 through second-order resonators (formant
// frequencies and bandwidths in Hz), normalised to the given peak.
inline std::vector<float> vowel(double f0, const std::vector<std::pair<double, double>>& formants, double seconds,
                                double peak = 0.5) {
  std::vector<double> x(static_cast<std::size_t>(std::lround(seconds * kRate)), 0.0);
  const double period = kRate / f0;
  for (double t = 0; t < static_cast<double>(x.size()); t += period) x[static_cast<std::size_t>(t)] = 1.0;
  for (const auto& [f, bw] : formants) {
    const double r = std::exp(-kPi * bw / kRate);
    const double a1 = 2.0 * r * std::cos(2.0 * kPi * f / kRate), a2 = -r * r;
    const double gain = 1.0 - a1 - a2;  // unit gain at DC
    double y1 = 0, y2 = 0;
    for (auto& s : x) {
      const double y = gain * s + a1 * y1 + a2 * y2;
      y2 = y1;
      y1 = y;
      s = y;
    }
  }
  double mx = 0;
  for (double s : x) mx = std::max(mx, std::abs(s));
  std::vector<float> out(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) out[i] = static_cast<float>(peak * x[i] / mx);
  return out;
}

}  // namespace speech_test
