// The echo canceller (echo_canceller.hpp): a partitioned-block frequency-domain adaptive filter
// (overlap-save, FFTs of two blocks) adapted as a Kalman filter, in two copies, one adapting and
// one cancelling; a follower of the echo path's delay; and a residual echo suppressor. FFTs:
// Eigen's unsupported FFT module (kissfft), real input, half spectrum.
#include <vita_audio/echo_canceller.hpp>

#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace vita::audio {

namespace {
using Spectrum = std::vector<std::complex<float>>;

double db_to_power(double db) { return std::pow(10.0, db / 10.0); }

double energy(const float* x, std::size_t n) {
  double s = 0;
  for (std::size_t i = 0; i < n; ++i) s += static_cast<double>(x[i]) * x[i];
  return s;
}

bool fast_fft_size(std::size_t n) {
  for (const std::size_t f : {2, 3, 5})
    while (n % f == 0) n /= f;
  return n == 1;
}
}  // namespace

std::size_t echo_block_for(std::size_t chunk, std::size_t most, std::size_t least) {
  for (std::size_t b = std::min(chunk, most); b >= std::max<std::size_t>(least, 1); --b)
    if (chunk % b == 0 && fast_fft_size(b)) return b;
  return 0;
}

// An ERLE measured over single-talk blocks: a block whose residual is far above what the
// estimate predicts (the coachee speaking, or the echo path changed) moves it only slowly, and as
// the echo it holds rather than as its energies: the coachee's voice is far louder than the echo
// the filter leaves, and in an average of energies a few blocks of it took the ERLE from 20 dB
// to 5 within a second of double talk (the suppressor, and the gate behind, then took the
// coachee for echo and they were never heard). Such a block counts as the echo estimate heard
// with twice the residual the ERLE predicts: over seconds of double talk the ERLE falls by 3 dB
// at most. It starts at 0 dB.
//
// The coachee's quiet syllables, 15 to 20 dB under a loud robot's echo, still pass for single
// talk that cancels poorly, and over a second of double talk at +10 dB coupling they can take the
// ERLE from 20 dB to 8 (the gate behind then rises over the coachee's voice). Letting blocks that
// cancel worse move it slowly (a fiftieth of the way, where better ones move it a tenth) kept
// those coachees heard, but was tried and rejected on 2026-12-24: a line's first words in a
// reverberant room, or the room's tail past the filter, truly cancel worse, and whole sessions
// then had false barge-ins: in the room with a 200 ms delay and rt60 600 ms, 6 and 9 of them in
// two runs; with a 600 ms filter, in 1 run of 3 there and 2 of 3 at +10 dB. The gate behind must
// see such moments at once.
class ErleMeter {
 public:
  void update(double sdd, double sff, double syy) {
    const double now = power();
    const double inst = sdd / std::max(sff, 1e-20);
    const bool single_talk = inst >= now / 4.0;
    const double a = single_talk ? 0.1 : 0.005;
    mic_ = (1 - a) * mic_ + a * (single_talk ? sdd : syy);
    residual_ = (1 - a) * residual_ + a * (single_talk ? sff : std::min(sff, 2.0 * syy / now));
  }
  double power() const { return mic_ / std::max(residual_, 1e-20); }
  double db() const { return 10.0 * std::log10(power()); }

 private:
  double mic_ = 1e-20, residual_ = 1e-20;
};

struct EchoCanceller::Impl {
  Impl(int rate_hz, std::size_t block_size, EchoCancellerOptions o)
      : opt(o), rate(rate_hz), b(block_size), n(2 * block_size), bins(block_size + 1) {
    if (rate <= 0 || b == 0) throw std::invalid_argument("echo canceller: rate and block must be positive");
    if (!(opt.step > 0 && opt.step <= 1))
      throw std::invalid_argument("echo canceller: step must be in (0, 1], got " + std::to_string(opt.step));
    p = std::max<std::size_t>(
        1, static_cast<std::size_t>(std::ceil(opt.filter_ms / 1000.0 * rate / static_cast<double>(b))));
    fft.SetFlag(Eigen::FFT<float>::HalfSpectrum);
    x.assign(p, Spectrum(bins));
    wf.assign(p, Spectrum(bins));
    wb.assign(p, Spectrum(bins));
    power.assign(bins, 0.0f);
    // The filter's uncertainty to begin with: as loud an echo as the room can make (coupling_db),
    // spread over the partitions.
    initial_uncertainty = static_cast<float>(db_to_power(opt.coupling_db) / static_cast<double>(p));
    uncertainty.assign(p, std::vector<float>(bins, initial_uncertainty));
    shadow.assign(p, Spectrum(bins));
    ys.assign(b, 0.0f);
    es.assign(b, 0.0f);
    error_power.assign(bins, 0.0f);
    gain_denominator.assign(bins, 0.0f);
    misaligned.assign(bins, 0.0f);
    follow = static_cast<int>(std::lround(opt.follow_delay_ms / 1000.0 * rate));
    if (follow > 0) {
      mic_history.assign(b + 2 * static_cast<std::size_t>(follow), 0.0f);
      estimate_history.assign(mic_history.size(), 0.0f);
      lag_residual.assign(2 * static_cast<std::size_t>(follow) + 1, 0.0);
      taps.assign(p * b, 0.0f);
      shifted.assign(p * b, 0.0f);
    }
    // The suppressor's watch on the reference goes tail_ms past the filter's span.
    reference_energy.assign(
        p + static_cast<std::size_t>(std::ceil(opt.tail_ms / 1000.0 * rate / static_cast<double>(b))), 0.0);
    previous.assign(b, 0.0f);
    time.assign(n, 0.0f);
    spec.assign(bins, {});
    error.assign(bins, {});
    mic_frame.assign(n, 0.0f);
    residual_frame.assign(n, 0.0f);
    s_dd.assign(bins, 0.0f);
    s_ee.assign(bins, 0.0f);
    s_xx.assign(bins, 0.0f);
    mic_spec.assign(bins, {});
    residual_spec.assign(bins, {});
    s_ed.assign(bins, {});
    s_xe.assign(bins, {});
    yf.assign(b, 0.0f);
    yb.assign(b, 0.0f);
    ef.assign(b, 0.0f);
    eb.assign(b, 0.0f);
    mic_in.assign(b, 0.0f);
    quiet = db_to_power(opt.reference_quiet_db);
    // Regularisation of the shadow's normalisation: the reference's power over the span when it
    // is at the quiet level, so that room noise in a pause of the robot teaches it nothing.
    shadow_delta = static_cast<float>(static_cast<double>(p) * static_cast<double>(n) * quiet);
    floor_gain = std::pow(10.0, -opt.suppress_db / 20.0);
    noise_rise = std::pow(10.0, 3.0 / 10.0 * static_cast<double>(b) / rate);  // a floor rises 3 dB/s at most
    tail_decay = std::pow(10.0, -3.0 * static_cast<double>(b) / rate / std::max(opt.tail_ms / 1000.0, 0.01));
    share_bin.assign(bins, 0.0f);
    gain_bin.assign(bins, 1.0f);
    noise_bin.assign(bins, 1e30);
    echo_bin.assign(bins, 0.0);
    smooth_bin.assign(bins, 0.0);
    est_frame.assign(n, 0.0f);
    est_windowed.assign(n, 0.0f);
    overlap.assign(b, 0.0f);
    zeros.assign(b, 0.0f);
    res_stft.assign(bins, {});
    est_stft.assign(bins, {});
    // A periodic Hann window's square root: analysis and synthesis, frames one block apart,
    // multiply to a Hann window whose shifted copies sum to 1.
    window.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      window[i] = static_cast<float>(std::sqrt(0.5 - 0.5 * std::cos(2.0 * M_PI * static_cast<double>(i) / n)));
  }

  // A frame of two blocks moves on by one: the newest block `newest` comes in at its end.
  void push_block(std::vector<float>& frame, const float* newest) const {
    std::copy(frame.begin() + static_cast<std::ptrdiff_t>(b), frame.end(), frame.begin());
    std::copy(newest, newest + b, frame.begin() + static_cast<std::ptrdiff_t>(b));
  }

  // Echo estimate of filter `w` over the reference history: the last block of the circular
  // convolution's inverse FFT (the overlap-save part that is linear convolution).
  void estimate(const std::vector<Spectrum>& w, std::vector<float>& y) {
    std::fill(spec.begin(), spec.end(), std::complex<float>{});
    for (std::size_t k = 0; k < p; ++k) {
      const Spectrum& xs = x[(head + p - k) % p];
      const Spectrum& ws = w[k];
      for (std::size_t i = 0; i < bins; ++i) spec[i] += ws[i] * xs[i];
    }
    fft.inv(time, spec, static_cast<Eigen::Index>(n));
    std::copy(time.begin() + static_cast<std::ptrdiff_t>(b), time.end(), y.begin());
  }

  void take_reference(const float* reference) {
    std::copy(previous.begin(), previous.end(), time.begin());
    std::copy(reference, reference + b, time.begin() + static_cast<std::ptrdiff_t>(b));
    std::copy(reference, reference + b, previous.begin());
    head = (head + 1) % p;
    Spectrum& xs = x[head];
    for (std::size_t i = 0; i < bins; ++i) power[i] -= std::norm(xs[i]);
    fft.fwd(xs, time);
    for (std::size_t i = 0; i < bins; ++i) power[i] = std::max(0.0f, power[i] + std::norm(xs[i]));
    energy_at = (energy_at + 1) % reference_energy.size();
    reference_energy[energy_at] = energy(reference, b) / static_cast<double>(b);
  }

  // The spectrum (into `error`) of a filter's error block `e` after a block of zeros: the
  // overlap-save frame whose correlation with the reference is the filter's gradient.
  void error_spectrum(const float* e) {
    std::fill(time.begin(), time.begin() + static_cast<std::ptrdiff_t>(b), 0.0f);
    std::copy(e, e + b, time.begin() + static_cast<std::ptrdiff_t>(b));
    fft.fwd(error, time);
  }

  // Adds the gradient in `spec` to the partition `w`, constrained to its first half (so that
  // each partition stays a linear, not circular, convolution).
  void add_constrained(Spectrum& w) {
    fft.inv(time, spec, static_cast<Eigen::Index>(n));
    std::fill(time.begin() + static_cast<std::ptrdiff_t>(b), time.end(), 0.0f);
    fft.fwd(spec, time);
    for (std::size_t i = 0; i < bins; ++i) w[i] += spec[i];
  }

  // One step of the adapting (background) filter on its error `e`: a frequency-domain Kalman
  // filter, diagonal per partition and bin (the state-space model of the echo path: it drifts a
  // little each block, and the microphone adds what is not echo). Each partition's gain in each
  // bin is its uncertainty over the error that uncertainty explains plus twice the error's
  // recent power: where the filter is uncertain and the error is echo it learns at about half an
  // NLMS step; where the error is the coachee's voice, or noise, it all but stops, bin by bin, so
  // the coachee speaking over the robot in one band does not stop it learning in the others.
  // The normalised LMS step it replaces needed a step control, which
  // could only be broadband, and its per-bin normalisation a floor: bands the robot's voice hardly
  // excites (above 1 kHz, 20 to 30 dB under its pitch) learnt so slowly that they were barely
  // cancelled after minutes of speech, and an echo path that moved by a sample was never learnt
  // there again.
  void adapt(const float* e) {
    error_spectrum(e);
    for (std::size_t i = 0; i < bins; ++i) {
      error_power[i] = 0.5f * error_power[i] + 0.5f * std::norm(error[i]);
      double explained = 0;
      for (std::size_t k = 0; k < p; ++k) explained += std::norm(x[(head + p - k) % p][i]) * uncertainty[k][i];
      gain_denominator[i] = static_cast<float>(explained + 2.0 * error_power[i] + 1e-20);
      // The echo that uncertainty leaves in the residual (half of it: the error is one block of two).
      misaligned[i] = static_cast<float>(0.5 * explained);
    }
    constexpr float drift = 1.0f - 0.9999f * 0.9999f;  // the echo path's drift per block, relative
    for (std::size_t k = 0; k < p; ++k) {
      const Spectrum& xs = x[(head + p - k) % p];
      Spectrum& ws = wb[k];
      std::vector<float>& pk = uncertainty[k];
      for (std::size_t i = 0; i < bins; ++i) {
        const float mu = static_cast<float>(opt.step) * pk[i] / gain_denominator[i];
        spec[i] = std::conj(xs[i]) * error[i] * mu;
        pk[i] = (1.0f - drift) * (1.0f - 0.5f * mu * std::norm(xs[i])) * pk[i] + drift * std::norm(ws[i]);
      }
      add_constrained(ws);
    }
  }

  // The shadow filter: a normalised LMS filter at a fixed step, with no step control, that
  // keeps learning whatever the microphone hears. The Kalman filter takes an echo path that has
  // changed (the loudspeaker moved, another room, a sound server's buffers resized) for the
  // coachee speaking, since its residual is suddenly far above what its uncertainty explains,
  // and all but stops learning; the shadow learns the new path within a second or two. The
  // coachee's voice makes the shadow wander, so it is only ever used when it has done much
  // better than the cancelling filter for a while (adopt_shadow). Per-bin normalisation,
  // regularised by a share of the mean power over the bins: a bin the reference hardly excites
  // (between the harmonics of a voiced sound) would otherwise take huge steps on what leaks
  // into it from its neighbours, and the filter would diverge.
  void adapt_shadow(const float* e) {
    error_spectrum(e);
    double mean = 0;
    for (std::size_t i = 0; i < bins; ++i) mean += power[i];
    const auto floor = static_cast<float>(0.05 * mean / static_cast<double>(bins)) + shadow_delta;
    for (std::size_t i = 0; i < bins; ++i) error[i] *= 0.5f / (power[i] + floor);
    for (std::size_t k = 0; k < p; ++k) {
      const Spectrum& xs = x[(head + p - k) % p];
      for (std::size_t i = 0; i < bins; ++i) spec[i] = std::conj(xs[i]) * error[i];
      add_constrained(shadow[k]);
    }
  }

  // When the shadow's residual has been under a quarter of the cancelling filter's for half a
  // second of the robot's voice, the echo path has changed: both filters take the shadow's, and
  // the Kalman filter's uncertainty goes back to where it began, so that it learns on from there.
  void adopt_shadow(double s_main, double s_shadow) {
    main_residual = 0.95 * main_residual + 0.05 * s_main;
    shadow_residual = 0.95 * shadow_residual + 0.05 * s_shadow;
    if (++blocks_since_adopt < 50 || !(4.0 * shadow_residual < main_residual)) return;
    wf = shadow;
    wb = shadow;
    for (auto& pk : uncertainty) std::fill(pk.begin(), pk.end(), initial_uncertainty);
    find_main_partition();
    ++state.path_changes;
    blocks_since_adopt = 0;
    main_residual = shadow_residual = 0;
  }

  // The echo path's delay, followed. The robot's lines are placed on the microphone's clock by
  // their stamps, and each line's first chunk by its own: a stamp's jitter, or its rounding to a
  // sample, moves a whole line's echo by a sample or more against the line before (in the
  // simulated room, by one sample from line to line). The filter, learnt at the old delay, then
  // cancels the echo's low frequencies still but hardly any of it above 1 kHz, where one sample
  // is a large part of a period, until it has learnt the path again. So the residual the
  // cancelling filter's echo estimate would leave at each lag within follow_delay_ms is kept over
  // the last few blocks; when the estimate explains most of the microphone and, moved by some
  // lag, would leave under a quarter of the residual it leaves where it is, both filters are
  // moved by that lag (exactly, in the time domain: the filter's taps shift), and the shadow
  // filter with them. The coachee's voice is no more alike to the estimate at one lag than at
  // another, so it cannot move the filter.
  void follow_delay(const float* mic, const float* y, bool active) {
    const auto f = static_cast<std::size_t>(follow);
    std::copy(mic_history.begin() + static_cast<std::ptrdiff_t>(b), mic_history.end(), mic_history.begin());
    std::copy(estimate_history.begin() + static_cast<std::ptrdiff_t>(b), estimate_history.end(),
              estimate_history.begin());
    std::copy(mic, mic + b, mic_history.end() - static_cast<std::ptrdiff_t>(b));
    std::copy(y, y + b, estimate_history.end() - static_cast<std::ptrdiff_t>(b));
    ++blocks_since_shift;
    if (!active || !state.converged) return;
    constexpr double keep = 0.8;  // about 50 ms of memory at 10 ms blocks
    // The estimate of the block `follow` samples ago, against the microphone up to `follow` earlier or later.
    double heard = 0;
    for (std::size_t i = 0; i < b; ++i) heard += static_cast<double>(mic_history[f + i]) * mic_history[f + i];
    lag_heard = keep * lag_heard + heard;
    for (std::size_t l = 0; l <= 2 * f; ++l) {
      double left = 0;
      for (std::size_t i = 0; i < b; ++i) {
        const double r = static_cast<double>(mic_history[l + i]) - estimate_history[f + i];
        left += r * r;
      }
      lag_residual[l] = keep * lag_residual[l] + left;
    }
    if (blocks_since_shift < 10) return;  // the histories span the last move; let the averages fill
    std::size_t best = f;
    for (std::size_t l = 0; l <= 2 * f; ++l)
      if (lag_residual[l] < lag_residual[best]) best = l;
    const bool explains = lag_residual[best] < 0.5 * lag_heard;
    if (best == 0 || best == 2 * f || best == f || !explains || !(lag_residual[f] > 4.0 * lag_residual[best])) return;
    const int lag = static_cast<int>(best) - follow;
    shift(wf, lag);
    shift(wb, lag);
    shift(shadow, lag);  // or it would look like a changed path
    ++state.delay_shifts;
    blocks_since_shift = 0;
    std::fill(lag_residual.begin(), lag_residual.end(), 0.0);
    lag_heard = 0;
  }

  // Filter `w` moved `lag` samples later (earlier when negative): its taps in the time domain,
  // partition by partition (each partition's second half is zero), shifted, and back.
  void shift(std::vector<Spectrum>& w, int lag) {
    for (std::size_t k = 0; k < p; ++k) {
      fft.inv(time, w[k], static_cast<Eigen::Index>(n));
      std::copy(time.begin(), time.begin() + static_cast<std::ptrdiff_t>(b),
                taps.begin() + static_cast<std::ptrdiff_t>(k * b));
    }
    const auto length = static_cast<std::ptrdiff_t>(taps.size());
    for (std::ptrdiff_t i = 0; i < length; ++i) {
      const std::ptrdiff_t from = i - lag;
      shifted[static_cast<std::size_t>(i)] = from >= 0 && from < length ? taps[static_cast<std::size_t>(from)] : 0.0f;
    }
    for (std::size_t k = 0; k < p; ++k) {
      std::copy(shifted.begin() + static_cast<std::ptrdiff_t>(k * b),
                shifted.begin() + static_cast<std::ptrdiff_t>((k + 1) * b), time.begin());
      std::fill(time.begin() + static_cast<std::ptrdiff_t>(b), time.end(), 0.0f);
      fft.fwd(w[k], time);
    }
  }

  // Whether the background's residual has been smaller than the foreground's by more than the
  // two filters' difference explains by chance (then it replaces the foreground), or much
  // larger (then it has wandered, near speech most likely, and is put back).
  void compare(double sff, double see, double dbf) {
    const double diff = sff - see;
    const double spread = sff * dbf;
    short_avg = 0.6 * short_avg + 0.4 * diff;
    short_var = 0.36 * short_var + 0.16 * spread;
    long_avg = 0.85 * long_avg + 0.15 * diff;
    long_var = 0.7225 * long_var + 0.0225 * spread;
    const bool better = diff * std::abs(diff) > spread || short_avg * std::abs(short_avg) > 0.5 * short_var ||
                        long_avg * std::abs(long_avg) > 0.25 * long_var;
    if (better && diff > 0) {
      wf = wb;
      find_main_partition();
      ++state.foreground_updates;
      short_avg = short_var = long_avg = long_var = 0;
      use_background = true;
      return;
    }
    const bool diverged = -diff * std::abs(diff) > 4.0 * spread || -short_avg * std::abs(short_avg) > 4.0 * short_var ||
                          -long_avg * std::abs(long_avg) > 4.0 * long_var;
    if (diverged && diff < 0) {
      wb = wf;
      ++state.background_resets;
      short_avg = short_var = long_avg = long_var = 0;
    }
  }

  // The partition of the cancelling filter with the most energy: the echo path's main delay,
  // at which the suppressor compares the reference with the microphone.
  void find_main_partition() {
    double most = -1;
    for (std::size_t k = 0; k < p; ++k) {
      double e = 0;
      for (const auto& v : wf[k]) e += std::norm(v);
      if (e > most) {
        most = e;
        main_partition = k;
      }
    }
  }

  // The share of the residual's energy that is echo, bin by bin (share_bin), from coherences:
  // the residual with the microphone (it is what the microphone heard, not cancelled) times the residual
  // with the reference at the echo path's delay (what is left is the robot's). The coachee's
  // voice is not coherent with the reference, however loud the robot is beside it; a sound the
  // filter has not learnt yet (a frequency band it never heard) leaves echo coherent with both,
  // whatever the filter's average ERLE says. (The microphone's coherence with the reference
  // once stood for the second: in double talk at 0 dB the microphone is half the robot's, so
  // the coachee's whole voice passed for echo and was suppressed by 20 to 40 dB.)
  void echo_share(const float* mic, const float* residual) {
    push_block(mic_frame, mic);
    push_block(residual_frame, residual);
    fft.fwd(mic_spec, mic_frame);
    fft.fwd(residual_spec, residual_frame);
    const Spectrum& xs = x[(head + p - main_partition) % p];
    constexpr float keep = 0.7f;  // about 30 ms of memory at 10 ms blocks
    // The coherence such short averages show between unrelated signals is about one over the
    // (1 + keep) / (1 - keep) blocks they average, 0.18. The coachee's voice has that much
    // coherence with the reference by chance, and counted as echo it took their first words
    // down by 7 to 9 dB when they spoke over the robot at 0 dB. Only coherence beyond 0.1 counts:
    // that gives 2 to 3 dB of those words back, where beyond the whole 0.18 let through echo
    // that only the coherence catches (in the suppressor's unit test the loudest block left
    // went from -11.4 to -9.4 dB of what was played, past the -10 dB the gate behind allows).
    constexpr double chance = 0.1;
    for (std::size_t i = 0; i < bins; ++i) {
      const auto d = mic_spec[i], e = residual_spec[i], r = xs[i];
      s_dd[i] = keep * s_dd[i] + (1 - keep) * std::norm(d);
      s_ee[i] = keep * s_ee[i] + (1 - keep) * std::norm(e);
      s_xx[i] = keep * s_xx[i] + (1 - keep) * std::norm(r);
      s_ed[i] = keep * s_ed[i] + (1 - keep) * e * std::conj(d);
      s_xe[i] = keep * s_xe[i] + (1 - keep) * r * std::conj(e);
      const double c_ed = std::norm(s_ed[i]) / (static_cast<double>(s_ee[i]) * s_dd[i] + 1e-30);
      const double c_xe = std::norm(s_xe[i]) / (static_cast<double>(s_xx[i]) * s_ee[i] + 1e-30);
      const double c_xe_beyond_chance = std::max(0.0, (std::min(1.0, c_xe) - chance) / (1.0 - chance));
      share_bin[i] = static_cast<float>(std::min(1.0, c_ed) * c_xe_beyond_chance);
    }
  }

  // The echo path's gain as the cancelling filter has learnt it: its echo estimate's energy
  // over the loudest reference of the span, on average while the robot speaks. It is computed
  // from the reference alone, so the coachee's voice cannot raise it.
  double echo_gain() const { return gain_reference > 0 ? gain_echo / gain_reference : 0.0; }
  void measure_gain(double syy, double reference_max, bool active) {
    if (!active) return;
    gain_echo = 0.98 * gain_echo + 0.02 * syy;
    gain_reference = 0.98 * gain_reference + 0.02 * reference_max * static_cast<double>(b);
    state.echo_gain_db = 10.0 * std::log10(std::max(echo_gain(), 1e-10));
  }

  // The filter's echo return loss enhancement (ERLE) over single-talk blocks, measured on all
  // blocks while the robot is heard (`erle`) and on the room's tail alone (`tail_erle`, below).
  void measure(double sdd, double sff, double syy, bool active, bool tail) {
    if (!active || sdd <= 0) return;
    erle.update(sdd, sff, syy);
    if (tail) tail_erle.update(sdd, sff, syy);
    state.erle_db = erle.db();
    active_s += static_cast<double>(b) / rate;
    if (state.erle_db >= opt.converged_erle_db || active_s >= opt.startup_s) state.converged = true;
  }

  // Whether the echo the microphone hears now is the room's tail alone: the robot has been
  // silent (30 dB under its loudest of the span) since the sound whose direct echo arrives now
  // was played. The filter cancels the tail much worse than the direct sound (its late taps
  // are small and learnt slowly: in the suppressor's unit test, 3 to 7 dB after two lines where
  // the whole echo loses 18), so the suppressor takes the ERLE measured on such blocks there.
  bool tail_only(double span_max) const {
    const std::size_t recent = std::min(reference_energy.size(), main_partition + 3);
    for (std::size_t k = 0; k < recent; ++k)
      if (reference_energy[(energy_at + reference_energy.size() - k) % reference_energy.size()] > 1e-3 * span_max)
        return false;
    return true;
  }

  // Until the filter has proved itself, the echo is taken to be as loud as the room can make
  // it (coupling_db over the loudest reference of the span and the tail) over the ERLE so far:
  // the first words of the first line, before the filter has learnt anything, must not be
  // taken for the coachee. A broadband gain on the residual `sff`; 1 once converged.
  double startup_gain(double sff, double reference_max) const {
    if (state.converged || sff <= 0) return 1.0;
    const double residual =
        db_to_power(opt.coupling_db) * reference_max * static_cast<double>(b) / std::max(1.0, erle.power());
    return std::sqrt(std::max(0.0, 1.0 - opt.overestimate * residual / sff));
  }

  // The residual echo suppressor, bin by bin, on a short-time spectrum of the residual (frames
  // of two blocks, a square-root Hann window for analysis and for synthesis, one block apart,
  // so that gains of 1 give the residual back, one block late). In each bin the echo left is
  // the largest of: the filter's echo estimate there over its measured ERLE (the tail's ERLE
  // while only the room's tail is heard; past the filter's span it decays as a room's tail may,
  // 30 dB in tail_ms); the share of the residual that is coherent with both the microphone and
  // the reference (echo_share); and the echo the Kalman filter's own uncertainty leaves in the
  // bin (a band the robot's voice has hardly excited yet: in the suppressor's unit test, a low
  // pitch at a line's end that the filter cancelled by 3 dB where the ERLE said 18). A bin whose residual
  // is not well above `overestimate` times that is attenuated, at most by suppress_db and never
  // under the room's noise in that bin. Bin by bin, a coachee speaking over a loud robot keeps
  // the bands where their voice stands above the robot's residual, where one gain for the whole
  // block took them down with the robot's.
  void suppress(const float* y, bool active, bool tail, double broadband, float* out) {
    // The residual's last two blocks are echo_share's frame (it has taken `e` already).
    push_block(est_frame, y);
    for (std::size_t i = 0; i < n; ++i) {
      time[i] = residual_frame[i] * window[i];
      est_windowed[i] = est_frame[i] * window[i];
    }
    fft.fwd(res_stft, time);
    fft.fwd(est_stft, est_windowed);
    const double enhancement = std::max(1.0, tail ? std::min(erle.power(), tail_erle.power()) : erle.power());
    noise_heard = noise_heard || !active;
    double before = 0, after = 0;
    for (std::size_t k = 0; k < bins; ++k) {
      const double ee = std::norm(res_stft[k]);
      // The room's noise in the bin: its quietest while the robot is silent (its echo would be
      // taken for noise), rising at most 3 dB/s when the room gets louder. Of the bin's power
      // smoothed over a few blocks, and three times that: the quietest of single frames of noise lies
      // far under its mean.
      smooth_bin[k] = 0.7 * smooth_bin[k] + 0.3 * ee;
      // Until the robot has first been silent (a canceller started while it speaks), the quietest
      // the bin has been so far stands for the noise: no noise known would hold every gain at 1.
      if (!active || !noise_heard)
        noise_bin[k] = std::min(noise_bin[k] * (active ? 1.0 : noise_rise), 3.0 * smooth_bin[k]);
      double g = 1.0;
      if (active && ee > 0) {
        echo_bin[k] = std::max(std::norm(est_stft[k]) / enhancement, echo_bin[k] * tail_decay);
        const double residual =
            std::max({echo_bin[k], static_cast<double>(share_bin[k]) * ee, static_cast<double>(misaligned[k])});
        g = std::sqrt(std::max(0.0, 1.0 - opt.overestimate * residual / ee)) * broadband;
        // Never under the room's noise: a detector behind would learn a floor the room does not have.
        g = std::clamp(g, std::max(floor_gain, std::sqrt(std::min(1.0, noise_bin[k] / ee))), 1.0);
      } else {
        echo_bin[k] *= tail_decay;
      }
      // The gain moves at once down (the echo's onset) and halfway up per block (the coachee's).
      gain_bin[k] = static_cast<float>(g < gain_bin[k] ? g : gain_bin[k] + 0.5 * (g - gain_bin[k]));
      before += ee;
      after += ee * gain_bin[k] * gain_bin[k];
      res_stft[k] *= gain_bin[k];
    }
    fft.inv(time, res_stft, static_cast<Eigen::Index>(n));
    for (std::size_t i = 0; i < b; ++i) {
      out[i] = overlap[i] + time[i] * window[i];
      overlap[i] = time[b + i] * window[b + i];
    }
    state.gain_db = before > 0 ? 10.0 * std::log10(std::max(after / before, 1e-18)) : 0.0;
  }

  void process(const float* mic, const float* reference, float* out) {
    take_reference(reference);
    estimate(wf, yf);
    estimate(wb, yb);
    estimate(shadow, ys);
    double sff = 0, see = 0, dbf = 0, syy = 0, sdd = 0;
    for (std::size_t i = 0; i < b; ++i) {
      const double d = mic[i];
      const double f = d - yf[i], g = d - yb[i];
      sff += f * f;
      see += g * g;
      dbf += (f - g) * (f - g);
      syy += static_cast<double>(yf[i]) * yf[i];
      sdd += d * d;
    }
    // The robot heard over the filter's span (the filter learns) and over the span and the
    // tail after it (the suppressor watches).
    double span_max = 0, reference_max = 0;
    for (std::size_t k = 0; k < reference_energy.size(); ++k) {
      const double e = reference_energy[(energy_at + reference_energy.size() - k) % reference_energy.size()];
      if (k < p) span_max = std::max(span_max, e);
      reference_max = std::max(reference_max, e);
    }
    const bool active = span_max > quiet;
    state.reference_active = active;
    // The residual of each filter, before the mic buffer may be overwritten (out may be mic).
    std::copy(mic, mic + b, mic_in.begin());
    double sss = 0;  // the shadow's residual
    for (std::size_t i = 0; i < b; ++i) {
      ef[i] = mic[i] - yf[i];
      eb[i] = mic[i] - yb[i];
      es[i] = mic[i] - ys[i];
      sss += static_cast<double>(es[i]) * es[i];
    }
    if (follow > 0) follow_delay(mic_in.data(), yf.data(), active);
    if (active) {
      adapt(eb.data());
      adapt_shadow(es.data());
      adopt_shadow(sff, sss);
    } else {
      for (auto& m : misaligned) m *= static_cast<float>(tail_decay);
    }
    use_background = false;
    compare(sff, see, dbf);
    // A residual louder than the microphone means the filter subtracted an echo that is not
    // there (taps it learnt off the echo path's delay, heard at a line's first words before
    // their echo arrives): the microphone as it is is nearer the truth.
    const double filtered = use_background ? see : sff;  // the cancelling filter's residual
    const bool worse = filtered > sdd;
    const std::vector<float>& e = worse ? mic_in : use_background ? eb : ef;
    const double se = worse ? sdd : filtered;
    const bool tail = active && tail_only(span_max);
    measure(sdd, filtered, syy, active, tail);
    measure_gain(syy, span_max, active);
    echo_share(mic_in.data(), e.data());
    if (!opt.suppress) {
      std::copy(e.begin(), e.end(), out);
      return;
    }
    // The echo the filter subtracted (none where the microphone passes as it is).
    const std::vector<float>& y = worse ? zeros : use_background ? yb : yf;
    suppress(y.data(), reference_max > quiet, tail, startup_gain(se, reference_max), out);
  }

  EchoCancellerOptions opt;
  int rate;
  std::size_t b, n, bins, p = 1, head = 0, energy_at = 0;
  Eigen::FFT<float> fft;
  std::vector<Spectrum> x, wf, wb;  // reference spectra (x[head] the newest), foreground and background filters
  std::vector<float> power;         // sum over the partitions of |x|^2, per bin
  // The Kalman filter's: its uncertainty per partition and bin, the error's recent power per bin
  // and the gains' common denominator.
  std::vector<std::vector<float>> uncertainty;
  std::vector<float> error_power, gain_denominator, misaligned;
  float initial_uncertainty = 0;
  // The shadow filter's: its filter, echo estimate and residual, its normalisation's floor, and
  // the residuals it and the cancelling filter have left lately.
  std::vector<Spectrum> shadow;
  std::vector<float> ys, es;
  float shadow_delta = 0;
  double main_residual = 0, shadow_residual = 0;
  std::size_t blocks_since_adopt = 0;
  // The delay follower's: how far it looks (samples), the microphone and the echo estimate of
  // the last block and `follow` samples each side, the residual at each lag and the microphone's
  // energy (averaged), and the filter's taps while it is moved.
  int follow = 0;
  std::size_t blocks_since_shift = 0;
  std::vector<float> mic_history, estimate_history, taps, shifted;
  std::vector<double> lag_residual;
  double lag_heard = 0;
  std::vector<double> reference_energy;
  std::vector<float> previous, time, yf, yb, ef, eb, mic_in;  // eb: the background's residual
  Spectrum spec, error;
  // The suppressor's smoothed spectra of the microphone, the residual and the reference at the
  // echo path's main delay (two-block frames), and their cross-spectra.
  std::vector<float> mic_frame, residual_frame, s_dd, s_ee, s_xx;
  Spectrum mic_spec, residual_spec, s_ed, s_xe;
  std::size_t main_partition = 0;
  double quiet = 0, floor_gain = 0.01, noise_rise = 1, tail_decay = 0;
  // The suppressor's: per bin the coherent share, the gain, the room's noise and the echo left;
  // the echo estimate's last two blocks; the synthesis's overlap.
  std::vector<float> share_bin, gain_bin, window, est_frame, est_windowed, overlap, zeros;
  std::vector<double> noise_bin, echo_bin, smooth_bin;
  bool noise_heard = false;  // the suppressor has seen a block without the robot: noise_bin is the room's
  Spectrum res_stft, est_stft;
  double short_avg = 0, short_var = 0, long_avg = 0, long_var = 0;
  ErleMeter erle, tail_erle;
  double active_s = 0, gain_echo = 0, gain_reference = 0;
  bool use_background = false;
  EchoCancellerState state;
};

EchoCanceller::EchoCanceller(int rate, std::size_t block, EchoCancellerOptions options)
    : impl_(std::make_unique<Impl>(rate, block, options)) {}
EchoCanceller::~EchoCanceller() = default;
EchoCanceller::EchoCanceller(EchoCanceller&&) noexcept = default;
EchoCanceller& EchoCanceller::operator=(EchoCanceller&&) noexcept = default;

void EchoCanceller::process(const float* mic, const float* reference, float* out) {
  impl_->process(mic, reference, out);
}
std::size_t EchoCanceller::block() const { return impl_->b; }
int EchoCanceller::rate() const { return impl_->rate; }
std::size_t EchoCanceller::partitions() const { return impl_->p; }
const EchoCancellerState& EchoCanceller::state() const { return impl_->state; }
double EchoCanceller::echo_left_db() const {
  const EchoCancellerState& s = impl_->state;
  const double most = impl_->opt.coupling_db;
  return s.converged ? std::clamp(s.echo_gain_db - s.erle_db, -60.0, most) : most;
}

}  // namespace vita::audio
