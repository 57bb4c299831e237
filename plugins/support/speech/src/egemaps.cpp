// The eGeMAPSv02 low-level descriptors (see egemaps.hpp and docs/speech-features.md).
// FFTs: Eigen's unsupported FFT module (its default kissfft back-end), real input, half spectrum.
#include <vita_speech/egemaps.hpp>

#include <Eigen/Core>
#include <unsupported/Eigen/FFT>
#include <unsupported/Eigen/Polynomials>

#include <algorithm>
#include <cmath>
#include <deque>
#include <numeric>

namespace vita::speech {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kShortFft = 512;
constexpr int kLongFft = 1024;
constexpr double kShortBinHz = static_cast<double>(kRate) / kShortFft;  // 31.25 Hz
constexpr double kLongBinHz = static_cast<double>(kRate) / kLongFft;    // 15.625 Hz
constexpr int kMelBands = 26;
constexpr double kMelLowHz = 20.0, kMelHighHz = 8000.0;
constexpr double kMelFloor = 9.3e-10;
constexpr double kHtkScale = 32768.0;  // HTK-compatible MFCC: samples in the 16-bit range
constexpr int kCepLifter = 22;
constexpr double kLpcRate = 11000.0;  // formants: the spectrum below 5.5 kHz, as an 11 kHz signal
constexpr int kLpcOrder = 11;
constexpr double kFormantMinHz = 50.0, kFormantMaxHz = 5450.0;
// Sub-harmonic summation (openSMILE cPitchShs: 15 harmonics, compression 0.85).
constexpr int kShsHarmonics = 15;
constexpr double kShsCompression = 0.85;
constexpr double kShsGridLowHz = 25.0;
constexpr double kShsGridHighHz = 7900.0;
constexpr int kShsPointsPerOctave = 48;
constexpr int kMaxHarmonics = 100;

double hz_to_mel(double hz) { return 1127.0 * std::log(1.0 + hz / 700.0); }
double mel_to_hz(double mel) { return 700.0 * (std::exp(mel / 1127.0) - 1.0); }

// openSMILE's equal-loudness weight (smileDsp_equalLoudnessWeight), omega = 2 pi f.
double equal_loudness_weight(double hz) {
  const double w = 2.0 * kPi * hz;
  const double w2 = w * w;
  const double a = w2 + 6.3e6;
  if (a <= 0) return 0.0;
  return 1e32 * (w2 + 56.8e6) * w2 * w2 / (a * a * (w2 + 0.38e9) * (std::pow(w, 7.0) + 1.7e31));
}

double to_db_ratio(double num, double den) { return (num > 0 && den > 0) ? 10.0 * std::log10(num / den) : 0.0; }

// Peak of a sampled curve around index k (3-point parabola): offset in (-0.5, 0.5) and height.
struct Peak {
  double offset = 0, value = 0;
};
Peak parabolic(double left, double centre, double right) {
  const double denom = left - 2.0 * centre + right;
  if (denom >= 0) return {0.0, centre};  // not a maximum: keep the sample
  const double p = std::clamp(0.5 * (left - right) / denom, -0.5, 0.5);
  return {p, centre - 0.25 * (left - right) * p};
}

// Least-squares slope of y against x.
double slope(const std::vector<double>& x, const std::vector<double>& y) {
  const auto n = static_cast<double>(x.size());
  if (x.size() < 2) return 0.0;
  const double mx = std::accumulate(x.begin(), x.end(), 0.0) / n;
  const double my = std::accumulate(y.begin(), y.end(), 0.0) / n;
  double sxy = 0, sxx = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
  }
  return sxx > 0 ? sxy / sxx : 0.0;
}

// Levinson-Durbin: LPC coefficients a[0..order] (a[0] = 1) from autocorrelation r[0..order].
bool levinson(const std::array<double, kLpcOrder + 1>& r, std::array<double, kLpcOrder + 1>& a) {
  a.fill(0.0);
  a[0] = 1.0;
  double err = r[0];
  if (err <= 0) return false;
  std::array<double, kLpcOrder + 1> prev{};
  for (int i = 1; i <= kLpcOrder; ++i) {
    double acc = r[static_cast<std::size_t>(i)];
    for (int j = 1; j < i; ++j) acc += a[static_cast<std::size_t>(j)] * r[static_cast<std::size_t>(i - j)];
    const double k = -acc / err;
    prev = a;
    for (int j = 1; j < i; ++j)
      a[static_cast<std::size_t>(j)] = prev[static_cast<std::size_t>(j)] + k * prev[static_cast<std::size_t>(i - j)];
    a[static_cast<std::size_t>(i)] = k;
    err *= (1.0 - k * k);
    if (err <= 0) return false;
  }
  return true;
}

// Normalised cross-correlation of two stretches of equal length.
double correlation(const float* a, const float* b, std::size_t n) {
  double ab = 0, aa = 0, bb = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ab += static_cast<double>(a[i]) * b[i];
    aa += static_cast<double>(a[i]) * a[i];
    bb += static_cast<double>(b[i]) * b[i];
  }
  return (aa > 0 && bb > 0) ? ab / std::sqrt(aa * bb) : 0.0;
}

// The local maximum of `acf` nearest `lag` (searching outwards, at most half a period away).
std::size_t nearest_acf_peak(const std::vector<double>& acf, double lag) {
  const auto centre = static_cast<long>(std::lround(lag));
  const long reach = std::max(1L, static_cast<long>(lag / 2));
  const long last = static_cast<long>(acf.size()) - 2;
  for (long d = 0; d <= reach; ++d) {
    for (long k : {centre - d, centre + d}) {
      if (k < 1 || k > last) continue;
      const auto i = static_cast<std::size_t>(k);
      if (acf[i] >= acf[i - 1] && acf[i] >= acf[i + 1]) return i;
    }
  }
  return static_cast<std::size_t>(std::clamp(centre, 1L, std::max(1L, last)));
}

}  // namespace

const std::array<std::string, kLldCount>& lld_names() {
  static const std::array<std::string, kLldCount> names = {
      "Loudness_sma3",
      "alphaRatio_sma3",
      "hammarbergIndex_sma3",
      "slope0-500_sma3",
      "slope500-1500_sma3",
      "spectralFlux_sma3",
      "mfcc1_sma3",
      "mfcc2_sma3",
      "mfcc3_sma3",
      "mfcc4_sma3",
      "F0semitoneFrom27.5Hz_sma3nz",
      "jitterLocal_sma3nz",
      "shimmerLocaldB_sma3nz",
      "HNRdBACF_sma3nz",
      "logRelF0-H1-H2_sma3nz",
      "logRelF0-H1-A3_sma3nz",
      "F1frequency_sma3nz",
      "F1bandwidth_sma3nz",
      "F1amplitudeLogRelF0_sma3nz",
      "F2frequency_sma3nz",
      "F2bandwidth_sma3nz",
      "F2amplitudeLogRelF0_sma3nz",
      "F3frequency_sma3nz",
      "F3bandwidth_sma3nz",
      "F3amplitudeLogRelF0_sma3nz",
  };
  return names;
}

bool smoothed_nonzero(int lld) { return lld >= f0_semitone; }

bool voiced_only(int lld) {
  return lld >= f0_semitone && lld != f1_frequency && lld != f1_bandwidth && lld != f2_frequency &&
         lld != f2_bandwidth && lld != f3_frequency && lld != f3_bandwidth;
}

double semitones_from_27_5(double f0_hz) {
  if (f0_hz <= 0) return 0.0;
  if (f0_hz <= 29.136) return 1.0;
  return 12.0 * std::log2(f0_hz / 27.5);
}

Periods find_periods(const float* x, std::size_t n, double f0_hz, int rate) {
  Periods out;
  if (f0_hz <= 0 || n == 0) return out;
  double period = static_cast<double>(rate) / f0_hz;
  if (static_cast<double>(n) < 2.5 * period) return out;
  auto refined_peak = [&](std::size_t lo, std::size_t hi) {  // argmax in [lo, hi], sub-sample
    std::size_t best = lo;
    for (std::size_t i = lo; i <= hi; ++i)
      if (x[i] > x[best]) best = i;
    double pos = static_cast<double>(best);
    if (best > 0 && best + 1 < n) pos += parabolic(x[best - 1], x[best], x[best + 1]).offset;
    return pos;
  };
  // Peak-to-peak amplitude of the period [b0, b1): its opening peak (at b0) less its lowest
  // point, each refined by a parabola through its neighbours, so that where the samples fall on
  // a peak does not read as shimmer. (The stretch's own maximum could be the rising edge of the
  // next period's peak.)
  auto peak_to_peak = [&](std::size_t b0, std::size_t b1) {
    std::size_t lo_i = b0;
    for (std::size_t i = b0; i < b1; ++i)
      if (x[i] < x[lo_i]) lo_i = i;
    auto refined = [&](std::size_t i, double sign) {
      if (i == 0 || i + 1 >= n) return static_cast<double>(x[i]);
      return sign * parabolic(sign * x[i - 1], sign * x[i], sign * x[i + 1]).value;
    };
    return refined(b0, 1.0) - refined(lo_i, -1.0);
  };
  double boundary = refined_peak(0, static_cast<std::size_t>(period) - 1);
  while (true) {
    const double lo = boundary + 0.9 * period, hi = boundary + 1.1 * period;
    if (hi + 1.0 >= static_cast<double>(n)) break;
    const double next = refined_peak(static_cast<std::size_t>(std::ceil(lo)), static_cast<std::size_t>(std::floor(hi)));
    const double length = next - boundary;
    // The period must look like the stretch after it (openSMILE's minCC 0.5); the last
    // period of the frame, with nothing after it, is not counted.
    const auto b0 = static_cast<std::size_t>(std::lround(boundary));
    const auto b1 = static_cast<std::size_t>(std::lround(next));
    const auto m = static_cast<std::size_t>(std::lround(length));
    if (m < 2 || b1 + m > n) break;
    if (correlation(x + b0, x + b1, m) < 0.5) break;
    out.lengths.push_back(length);
    out.amplitudes.push_back(peak_to_peak(b0, b1));
    boundary = next;
    period = length;
  }
  return out;
}

namespace {
double mean_relative_difference(const std::vector<double>& v) {
  if (v.size() < 2) return -1.0;
  double diff = 0;
  for (std::size_t i = 1; i < v.size(); ++i) diff += std::abs(v[i] - v[i - 1]);
  diff /= static_cast<double>(v.size() - 1);
  const double mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  return mean > 0 ? std::min(1.0, diff / mean) : -1.0;
}
}  // namespace

double local_jitter(const Periods& p) { return mean_relative_difference(p.lengths); }

double local_shimmer_db(const Periods& p) {
  const double s = mean_relative_difference(p.amplitudes);
  return s < 0 ? -1.0 : 20.0 * std::log10(1.0 + s);
}

double hnr_from_acf(const std::vector<double>& acf, double f0_hz, int rate) {
  if (acf.size() < 3 || f0_hz <= 0 || acf[0] <= 0) return 0.0;
  const double b = acf[nearest_acf_peak(acf, static_cast<double>(rate) / f0_hz)];
  const double a = acf[0];
  const double ratio = (a - b) > 0 ? b / (a - b) : 1e11;
  return 10.0 * std::log10(std::clamp(ratio, 1e-9, 1e11));
}

struct LldExtractor::Impl {
  ExtractorOptions opt;
  Eigen::FFT<double> fft;
  std::vector<double> hamming, gauss, gauss_acf;  // gauss_acf: the window's own autocorrelation
  // Mel bank: for each band, the bins and weights of its triangle.
  struct Band {
    std::size_t first = 0;
    std::vector<double> weights;
    double loudness_weight = 0;
  };
  std::vector<Band> bands;
  std::array<std::array<double, kMelBands>, 4> dct{};  // MFCC 1..4, liftered
  std::vector<double> shs_grid_hz;
  std::array<double, kShsHarmonics + 1> shs_offset{};  // grid points from F0 to harmonic h
  // cos(2 pi f_k l / 11 kHz) for the bins below 5.5 kHz and lags 0..11 (formant LPC).
  std::size_t lpc_last_bin = 0;
  std::vector<std::array<double, kLpcOrder + 1>> lpc_cos;

  // Stream state.
  std::vector<float> buffer;  // samples from absolute index buffer_start on
  std::int64_t buffer_start = 0;
  std::int64_t seen = 0;
  std::int64_t next_frame = 0;
  std::vector<double> prev_magnitude;  // for the flux
  double prev_jitter = 0, prev_shimmer = 0, prev_f0 = 0;
  std::deque<LldFrame> pending;  // analysed, waiting for the next frame to be smoothed

  // Scratch.
  std::vector<double> frame_in;
  std::vector<std::complex<double>> spec;
  std::vector<double> power, magnitude, long_mag, acf, corrected, shs_log;

  explicit Impl(ExtractorOptions o) : opt(o) {
    hamming.resize(kShortFrame);
    for (int n = 0; n < kShortFrame; ++n)
      hamming[static_cast<std::size_t>(n)] = 0.54 - 0.46 * std::cos(2.0 * kPi * n / (kShortFrame - 1));
    gauss.resize(kLongFrame);
    const double half = (kLongFrame - 1) / 2.0;
    for (int n = 0; n < kLongFrame; ++n) {
      const double z = (n - half) / (0.4 * half);
      gauss[static_cast<std::size_t>(n)] = std::exp(-0.5 * z * z);
    }
    gauss_acf.assign(kLongFrame, 0.0);
    for (std::size_t l = 0; l < gauss.size(); ++l)
      for (std::size_t i = 0; i + l < gauss.size(); ++i) gauss_acf[l] += gauss[i] * gauss[i + l];

    // Triangular bands equally spaced in mel between 20 Hz and 8 kHz.
    const double lo = hz_to_mel(kMelLowHz), hi = hz_to_mel(kMelHighHz);
    const double step = (hi - lo) / (kMelBands + 1);
    for (int m = 0; m < kMelBands; ++m) {
      const double left = mel_to_hz(lo + m * step), centre = mel_to_hz(lo + (m + 1) * step),
                   right = mel_to_hz(lo + (m + 2) * step);
      Band band;
      band.loudness_weight = equal_loudness_weight(centre);
      bool started = false;
      for (int k = 0; k <= kShortFft / 2; ++k) {
        const double f = k * kShortBinHz;
        double w = 0;
        if (f > left && f <= centre) w = (f - left) / (centre - left);
        else if (f > centre && f < right) w = (right - f) / (right - centre);
        if (w <= 0) {
          if (started) break;
          continue;
        }
        if (!started) band.first = static_cast<std::size_t>(k);
        started = true;
        band.weights.push_back(w);
      }
      bands.push_back(std::move(band));
    }
    for (int i = 1; i <= 4; ++i) {
      const double lifter = 1.0 + (kCepLifter / 2.0) * std::sin(kPi * i / kCepLifter);
      for (int m = 0; m < kMelBands; ++m)
        dct[static_cast<std::size_t>(i - 1)][static_cast<std::size_t>(m)] =
            lifter * std::sqrt(2.0 / kMelBands) * std::cos(kPi * i * (m + 0.5) / kMelBands);
    }
    for (double f = kShsGridLowHz; f <= kShsGridHighHz; f *= std::exp2(1.0 / kShsPointsPerOctave))
      shs_grid_hz.push_back(f);
    for (int h = 1; h <= kShsHarmonics; ++h)
      shs_offset[static_cast<std::size_t>(h)] = kShsPointsPerOctave * std::log2(static_cast<double>(h));
    lpc_last_bin = static_cast<std::size_t>(std::floor(kLpcRate / 2.0 / kShortBinHz));
    lpc_cos.resize(lpc_last_bin + 1);
    for (std::size_t k = 0; k <= lpc_last_bin; ++k) {
      const double f = static_cast<double>(k) * kShortBinHz;
      const double weight = (k == 0 || k == lpc_last_bin) ? 1.0 : 2.0;  // both halves of the spectrum
      for (int l = 0; l <= kLpcOrder; ++l)
        lpc_cos[k][static_cast<std::size_t>(l)] = weight * std::cos(2.0 * kPi * f * l / kLpcRate);
    }
    fft.SetFlag(Eigen::FFT<double>::HalfSpectrum);
  }

  // |FFT|^2 and |FFT| of `n` windowed samples zero-padded to `size`.
  void spectrum(const float* x, const std::vector<double>& window, int size, std::vector<double>& pow_out,
                std::vector<double>* mag_out) {
    frame_in.assign(static_cast<std::size_t>(size), 0.0);
    for (std::size_t i = 0; i < window.size(); ++i) frame_in[i] = static_cast<double>(x[i]) * window[i];
    spec.resize(static_cast<std::size_t>(size / 2 + 1));
    fft.fwd(spec.data(), frame_in.data(), size);
    pow_out.resize(spec.size());
    if (mag_out) mag_out->resize(spec.size());
    for (std::size_t k = 0; k < spec.size(); ++k) {
      pow_out[k] = std::norm(spec[k]);
      if (mag_out) (*mag_out)[k] = std::sqrt(pow_out[k]);
    }
  }

  void analyse_short(const float* x, LldVector& v, std::array<double, 3>& formant_hz) {
    spectrum(x, hamming, kShortFft, power, &magnitude);
    // Mel bands (power), loudness and MFCC.
    double loud = 0;
    std::array<double, kMelBands> log_mel{};
    for (std::size_t m = 0; m < bands.size(); ++m) {
      double e = 0;
      const auto& b = bands[m];
      for (std::size_t j = 0; j < b.weights.size(); ++j) e += b.weights[j] * power[b.first + j];
      loud += std::pow(std::max(e, kMelFloor) * b.loudness_weight, 0.33);
      log_mel[m] = std::log(std::max(e * kHtkScale * kHtkScale, 1.0));
    }
    v[loudness] = loud / kMelBands;
    for (std::size_t i = 0; i < 4; ++i) {
      double c = 0;
      for (std::size_t m = 0; m < kMelBands; ++m) c += dct[i][m] * log_mel[m];
      v[static_cast<std::size_t>(mfcc1) + i] = c;
    }
    // Band energies and maxima.
    double low = 0, high = 0, max_low = 0, max_high = 0;
    std::vector<double> f05, l05, f515, l515;
    double flux = 0;
    int flux_bins = 0;
    for (std::size_t k = 0; k < power.size(); ++k) {
      const double f = static_cast<double>(k) * kShortBinHz;
      if (f < 1000.0) low += power[k];
      else if (f <= 5000.0) high += power[k];
      if (f < 2000.0) max_low = std::max(max_low, power[k]);
      else if (f <= 5000.0) max_high = std::max(max_high, power[k]);
      const double level = 10.0 * std::log10(std::max(power[k], 1e-10));
      if (f <= 500.0) {
        f05.push_back(f);
        l05.push_back(level);
      }
      if (f >= 500.0 && f <= 1500.0) {
        f515.push_back(f);
        l515.push_back(level);
      }
      if (f <= 5000.0) {
        if (!prev_magnitude.empty()) {
          const double d = magnitude[k] - prev_magnitude[k];
          flux += d * d;
        }
        ++flux_bins;
      }
    }
    v[alpha_ratio] = to_db_ratio(high, low);
    v[hammarberg_index] = to_db_ratio(max_low, max_high);
    v[slope_0_500] = slope(f05, l05);
    v[slope_500_1500] = slope(f515, l515);
    v[spectral_flux] = prev_magnitude.empty() ? 0.0 : std::sqrt(flux / flux_bins);
    prev_magnitude = magnitude;

    // Formants: the autocorrelation of the spectrum below 5.5 kHz seen as an 11 kHz signal,
    // LPC of order 11, the roots' angles and radii.
    std::array<double, kLpcOrder + 1> r{};
    for (std::size_t k = 0; k <= lpc_last_bin && k < power.size(); ++k)
      for (std::size_t l = 0; l <= kLpcOrder; ++l) r[l] += power[k] * lpc_cos[k][l];
    formant_hz = {0, 0, 0};
    v[f1_frequency] = v[f1_bandwidth] = v[f2_frequency] = v[f2_bandwidth] = v[f3_frequency] = v[f3_bandwidth] = 0;
    std::array<double, kLpcOrder + 1> a{};
    if (!levinson(r, a)) return;
    Eigen::Matrix<double, kLpcOrder + 1, 1> poly;
    for (int i = 0; i <= kLpcOrder; ++i) poly[i] = a[static_cast<std::size_t>(kLpcOrder - i)];
    Eigen::PolynomialSolver<double, kLpcOrder> solver(poly);
    std::vector<std::pair<double, double>> formants;  // (frequency, bandwidth)
    for (Eigen::Index i = 0; i < solver.roots().size(); ++i) {
      const auto z = solver.roots()[i];
      if (z.imag() <= 1e-9) continue;
      const double f = std::arg(z) * kLpcRate / (2.0 * kPi);
      const double bw = -std::log(std::abs(z)) * kLpcRate / kPi;
      if (f > kFormantMinHz && f < kFormantMaxHz &&
          (opt.formant_max_bandwidth_hz <= 0 || bw <= opt.formant_max_bandwidth_hz))
        formants.emplace_back(f, bw);
    }
    std::sort(formants.begin(), formants.end());
    const std::array<int, 3> freq_col = {f1_frequency, f2_frequency, f3_frequency};
    const std::array<int, 3> bw_col = {f1_bandwidth, f2_bandwidth, f3_bandwidth};
    for (std::size_t i = 0; i < 3 && i < formants.size(); ++i) {
      v[static_cast<std::size_t>(freq_col[i])] = formants[i].first;
      v[static_cast<std::size_t>(bw_col[i])] = formants[i].second;
      formant_hz[i] = formants[i].first;
    }
  }

  // Sub-harmonic summation on a log-frequency grid: candidates (Hz, score), best first.
  std::vector<std::pair<double, double>> shs_candidates() {
    shs_log.resize(shs_grid_hz.size());
    for (std::size_t j = 0; j < shs_grid_hz.size(); ++j) {
      const double bin = shs_grid_hz[j] / kLongBinHz;
      const auto k = static_cast<std::size_t>(bin);
      const double frac = bin - static_cast<double>(k);
      shs_log[j] = k + 1 < long_mag.size() ? long_mag[k] * (1.0 - frac) + long_mag[k + 1] * frac : 0.0;
    }
    auto at = [&](double idx) {
      const auto k = static_cast<std::size_t>(idx);
      if (k + 1 >= shs_log.size()) return 0.0;
      const double frac = idx - static_cast<double>(k);
      return shs_log[k] * (1.0 - frac) + shs_log[k + 1] * frac;
    };
    const double per_oct = kShsPointsPerOctave;
    const auto first = static_cast<std::size_t>(std::ceil(per_oct * std::log2(opt.min_f0_hz / kShsGridLowHz)));
    const auto last = static_cast<std::size_t>(std::floor(per_oct * std::log2(opt.max_f0_hz / kShsGridLowHz)));
    std::vector<double> score(last + 2, 0.0);
    for (std::size_t j = first > 0 ? first - 1 : 0; j <= last + 1 && j < shs_grid_hz.size(); ++j) {
      double s = 0, w = 1;
      for (int h = 1; h <= kShsHarmonics; ++h, w *= kShsCompression) {
        if (shs_grid_hz[j] * h >= kShsGridHighHz) break;
        s += w * at(static_cast<double>(j) + shs_offset[static_cast<std::size_t>(h)]);
      }
      score[j] = s;
    }
    std::vector<std::pair<double, double>> out;
    for (std::size_t j = std::max<std::size_t>(first, 1); j <= last && j + 1 < score.size(); ++j) {
      if (score[j] > 0 && score[j] >= score[j - 1] && score[j] > score[j + 1]) {
        const auto p = parabolic(score[j - 1], score[j], score[j + 1]);
        out.emplace_back(kShsGridLowHz * std::exp2((static_cast<double>(j) + p.offset) / per_oct), p.value);
      }
    }
    std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
    return out;
  }

  void analyse_long(const float* x, const std::array<double, 3>& formant_hz, LldVector& v, double& f0_out) {
    for (int c = f0_semitone; c < kLldCount; ++c) {
      if (voiced_only(c)) v[static_cast<std::size_t>(c)] = 0.0;
    }
    v[f1_amplitude] = v[f2_amplitude] = v[f3_amplitude] = kUnvoicedLogRel;
    f0_out = 0;
    // Energy gate on the windowed frame.
    double energy = 0;
    for (std::size_t i = 0; i < gauss.size(); ++i) {
      const double s = static_cast<double>(x[i]) * gauss[i];
      energy += s * s;
    }
    if (std::sqrt(energy / kLongFrame) <= opt.energy_gate) {
      prev_f0 = 0;
      return;
    }
    spectrum(x, gauss, kLongFft, power, &long_mag);
    // Autocorrelation: inverse FFT of the power spectrum, as openSMILE (the 1024-point FFT
    // wraps lags beyond 64 samples around, where the Gaussian window's tails leave almost nothing).
    for (std::size_t k = 0; k < power.size(); ++k) spec[k] = power[k];
    acf.resize(kLongFft);
    fft.inv(acf.data(), spec.data(), kLongFft);
    acf.resize(kLongFrame);

    auto candidates = shs_candidates();
    if (candidates.empty()) {
      prev_f0 = 0;
      return;
    }
    double f0 = candidates.front().first;
    // Continuity in place of openSMILE's Viterbi smoother: a strong candidate within two
    // semitones of the previous frame's F0 wins over a slightly stronger octave jump.
    if (prev_f0 > 0) {
      for (const auto& [f, s] : candidates) {
        if (s < 0.8 * candidates.front().second) break;
        if (std::abs(12.0 * std::log2(f / prev_f0)) <= 2.0) {
          f0 = f;
          break;
        }
      }
    }
    // Voicing: the window-corrected autocorrelation at the candidate's period; the period is
    // refined on it.
    corrected.assign(acf.size(), 0.0);
    for (std::size_t l = 0; l < acf.size(); ++l)
      corrected[l] = gauss_acf[l] > 1e-3 * gauss_acf[0] ? acf[l] / gauss_acf[l] : 0.0;
    const double lag = static_cast<double>(kRate) / f0;
    const std::size_t peak = nearest_acf_peak(corrected, lag);
    if (peak < 1 || peak + 1 >= corrected.size() || corrected[0] <= 0) {
      prev_f0 = 0;
      return;
    }
    const auto refined = parabolic(corrected[peak - 1], corrected[peak], corrected[peak + 1]);
    const double voicing = refined.value / corrected[0];
    const double refined_lag = static_cast<double>(peak) + refined.offset;
    if (voicing < opt.voicing_threshold || std::abs(refined_lag / lag - 1.0) > 0.1) {
      prev_f0 = 0;
      return;
    }
    f0 = static_cast<double>(kRate) / refined_lag;
    if (f0 < opt.min_f0_hz || f0 > opt.max_f0_hz) {
      prev_f0 = 0;
      return;
    }
    prev_f0 = f0;
    f0_out = f0;
    v[f0_semitone] = semitones_from_27_5(f0);
    v[hnr_db] = hnr_from_acf(acf, f0, kRate);

    // Jitter and shimmer on the waveform; a frame without two periods repeats the last value.
    const auto periods = find_periods(x, kLongFrame, f0, kRate);
    const double j = local_jitter(periods), s = local_shimmer_db(periods);
    if (j >= 0) prev_jitter = j;
    if (s >= 0) prev_shimmer = s;
    v[jitter_local] = prev_jitter;
    v[shimmer_local_db] = prev_shimmer;

    // Harmonic levels relative to the F0 peak (index 0 is F0, as openSMILE's H0).
    std::vector<double> harm_hz, harm_rel;
    double a0 = 0;
    const double half_width = std::max(1.0, std::round(0.3 * f0 / kLongBinHz));
    for (int h = 0; h < kMaxHarmonics; ++h) {
      const double centre_hz = (h + 1) * f0;
      if (centre_hz >= kShsGridHighHz) break;
      const double centre = centre_hz / kLongBinHz;
      const auto lo = static_cast<std::size_t>(std::max(1.0, centre - half_width));
      const auto hi = static_cast<std::size_t>(std::min(static_cast<double>(long_mag.size() - 2), centre + half_width));
      if (lo > hi) break;
      std::size_t best = lo;
      for (std::size_t k = lo; k <= hi; ++k)
        if (long_mag[k] > long_mag[best]) best = k;
      const auto p = parabolic(long_mag[best - 1], long_mag[best], long_mag[best + 1]);
      const double amp = std::max(p.value, 1e-12);
      if (h == 0) a0 = amp;
      harm_hz.push_back((static_cast<double>(best) + p.offset) * kLongBinHz);
      harm_rel.push_back(std::max(-200.0, 20.0 * std::log10(amp / a0)));
    }
    if (harm_rel.size() >= 3) v[h1_h2] = std::clamp(harm_rel[1] - harm_rel[2], -201.0, 201.0);
    auto strongest_near = [&](double formant) {  // relative level, or nullopt-like NaN
      double best = -1e300;
      for (std::size_t h = 0; h < harm_hz.size(); ++h)
        if (formant > 0 && harm_hz[h] >= 0.8 * formant && harm_hz[h] <= 1.2 * formant)
          best = std::max(best, harm_rel[h]);
      return best;
    };
    const std::array<int, 3> amp_col = {f1_amplitude, f2_amplitude, f3_amplitude};
    for (std::size_t i = 0; i < 3; ++i) {
      const double best = strongest_near(formant_hz[i]);
      v[static_cast<std::size_t>(amp_col[i])] = best > -1e299 ? best : 0.0;
    }
    const double a3 = strongest_near(formant_hz[2]);
    if (harm_rel.size() >= 2 && a3 > -1e299) v[h1_a3] = std::clamp(harm_rel[1] - a3, -201.0, 201.0);
  }

  // Smoothed frame t from raw frames t-1, t, t+1 (sma3; sma3nz ignores zeros).
  static LldFrame smooth(const LldFrame& before, const LldFrame& at, const LldFrame& after) {
    LldFrame out = at;
    for (int c = 0; c < kLldCount; ++c) {
      const auto i = static_cast<std::size_t>(c);
      if (!smoothed_nonzero(c)) {
        out.values[i] = (before.raw[i] + at.raw[i] + after.raw[i]) / 3.0;
        continue;
      }
      if (at.raw[i] == 0.0) {
        out.values[i] = 0.0;
        continue;
      }
      double sum = 0;
      int n = 0;
      for (const double x : {before.raw[i], at.raw[i], after.raw[i]}) {
        if (x != 0.0) {
          sum += x;
          ++n;
        }
      }
      out.values[i] = sum / n;
    }
    return out;
  }

  void emit_ready(std::vector<LldFrame>& out, bool at_end) {
    // pending holds [t-1 (or nothing at the start), t, t+1...]; frame `pending[1]` is
    // smoothed once pending[2] exists.
    while (pending.size() >= 3 || (at_end && pending.size() >= 2)) {
      const LldFrame& before = pending[0];
      const LldFrame& at = pending[1];
      const LldFrame& after = pending.size() >= 3 ? pending[2] : pending[1];
      out.push_back(smooth(before, at, after));
      pending.pop_front();
    }
  }

  void analyse_frame(const float* x, std::vector<LldFrame>& out) {
    LldFrame f;
    f.index = next_frame;
    f.t_s = static_cast<double>(next_frame) * kHop / kRate;
    std::array<double, 3> formants{};
    analyse_short(x, f.raw, formants);
    analyse_long(x, formants, f.raw, f.f0_hz);
    f.voiced = f.f0_hz > 0;
    if (pending.empty()) pending.push_back(f);  // the first frame is its own left neighbour
    pending.push_back(f);
    ++next_frame;
    emit_ready(out, false);
  }
};

LldExtractor::LldExtractor(ExtractorOptions options) : impl_(std::make_unique<Impl>(options)) {}
LldExtractor::~LldExtractor() = default;
LldExtractor::LldExtractor(LldExtractor&&) noexcept = default;
LldExtractor& LldExtractor::operator=(LldExtractor&&) noexcept = default;

std::int64_t LldExtractor::samples_seen() const { return impl_->seen; }

void LldExtractor::process(const float* samples, std::size_t n, std::vector<LldFrame>& out) {
  auto& s = *impl_;
  s.buffer.insert(s.buffer.end(), samples, samples + n);
  s.seen += static_cast<std::int64_t>(n);
  while (true) {
    const std::int64_t start = s.next_frame * kHop;
    if (start + kLongFrame > s.seen) break;
    s.analyse_frame(s.buffer.data() + (start - s.buffer_start), out);
  }
  // Keep only what the next frame needs.
  const std::int64_t keep_from = s.next_frame * kHop;
  if (keep_from > s.buffer_start) {
    const auto drop = static_cast<std::size_t>(
        std::min<std::int64_t>(keep_from - s.buffer_start, static_cast<std::int64_t>(s.buffer.size())));
    s.buffer.erase(s.buffer.begin(), s.buffer.begin() + static_cast<std::ptrdiff_t>(drop));
    s.buffer_start += static_cast<std::int64_t>(drop);
  }
}

void LldExtractor::finish(std::vector<LldFrame>& out) {
  impl_->emit_ready(out, true);
  impl_->pending.clear();
}

std::vector<LldFrame> extract(const std::vector<float>& samples_16k, ExtractorOptions options) {
  LldExtractor x(options);
  std::vector<LldFrame> out;
  x.process(samples_16k.data(), samples_16k.size(), out);
  x.finish(out);
  return out;
}

}  // namespace vita::speech
