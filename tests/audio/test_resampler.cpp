// The polyphase windowed-sinc resampler: exact lengths, streaming equal to one-shot, tones
// kept at their frequency and amplitude, and what lies above the new Nyquist removed.
#include "audio_helpers.hpp"

#include <vita_audio/resampler.hpp>

#include <complex>
#include <random>

using audio_test::sine;
using vita::audio::Resampler;

namespace {

std::vector<float> convert(Resampler& r, const std::vector<float>& in, std::size_t chunk) {
  std::vector<float> out;
  const auto ch = static_cast<std::size_t>(r.channels());
  for (std::size_t i = 0; i < in.size() / ch; i += chunk) {
    const std::size_t n = std::min(chunk, in.size() / ch - i);
    r.process(in.data() + i * ch, n, out);
  }
  r.flush(out);
  return out;
}

// Amplitude of the component at `hz` and the RMS of what remains after subtracting it, over
// samples [from, to): a least-squares fit of a sine and a cosine at exactly that frequency.
struct ToneFit {
  double amplitude = 0, residual_rms = 0;
};
ToneFit fit_tone(const std::vector<float>& y, int rate, double hz, std::size_t from, std::size_t to) {
  double ss = 0, sc = 0, cc = 0, ys = 0, yc = 0;
  for (std::size_t i = from; i < to; ++i) {
    const double w = 2.0 * audio_test::kPi * hz * static_cast<double>(i) / rate;
    const double s = std::sin(w), c = std::cos(w);
    ss += s * s;
    cc += c * c;
    sc += s * c;
    ys += y[i] * s;
    yc += y[i] * c;
  }
  const double det = ss * cc - sc * sc;
  const double a = (ys * cc - yc * sc) / det, b = (yc * ss - ys * sc) / det;
  double res = 0;
  for (std::size_t i = from; i < to; ++i) {
    const double w = 2.0 * audio_test::kPi * hz * static_cast<double>(i) / rate;
    const double e = y[i] - a * std::sin(w) - b * std::cos(w);
    res += e * e;
  }
  return {std::hypot(a, b), std::sqrt(res / static_cast<double>(to - from))};
}

double rms(const std::vector<float>& y, std::size_t from, std::size_t to) {
  double s = 0;
  for (std::size_t i = from; i < to; ++i) s += static_cast<double>(y[i]) * y[i];
  return std::sqrt(s / static_cast<double>(to - from));
}

}  // namespace

TEST_CASE("resampled lengths are exactly ceil(N * out / in), however the input is chunked", "[audio][resampler]") {
  const std::vector<std::pair<int, int>> ratios = {{44100, 16000}, {16000, 48000}, {22050, 16000}, {48000, 44100},
                                                   {8000, 16000},  {16000, 8000},  {16000, 16000}};
  std::mt19937 gen(3);
  for (const auto& [in_rate, out_rate] : ratios) {
    for (const std::size_t n : {std::size_t{1}, std::size_t{999}, std::size_t{12345}, std::size_t{44100}}) {
      INFO(in_rate << " -> " << out_rate << ", " << n << " frames");
      const auto x = audio_test::noise(in_rate, static_cast<double>(n) / in_rate, -10.0);
      Resampler whole(in_rate, out_rate, 1);
      const auto one_shot = convert(whole, x, n);
      const auto expected = (static_cast<std::int64_t>(n) * out_rate + in_rate - 1) / in_rate;
      CHECK(static_cast<std::int64_t>(one_shot.size()) == expected);
      CHECK(whole.output_frames_for(static_cast<std::int64_t>(n)) == expected);

      // Random chunk sizes give the same samples, bit for bit.
      Resampler streamed(in_rate, out_rate, 1);
      std::vector<float> out;
      std::size_t i = 0;
      while (i < x.size()) {
        const std::size_t k =
            std::min<std::size_t>(std::uniform_int_distribution<std::size_t>(1, 700)(gen), x.size() - i);
        streamed.process(x.data() + i, k, out);
        i += k;
      }
      streamed.flush(out);
      CHECK(out == one_shot);
    }
  }
}

TEST_CASE("a tone keeps its frequency and amplitude through resampling", "[audio][resampler]") {
  struct Case {
    int in_rate, out_rate;
    double hz;
  };
  for (const auto& c : {Case{44100, 16000, 1000.0}, Case{44100, 16000, 5000.0}, Case{16000, 48000, 440.0},
                        Case{22050, 16000, 3000.0}, Case{48000, 44100, 10000.0}, Case{8000, 16000, 2500.0}}) {
    INFO(c.in_rate << " -> " << c.out_rate << " at " << c.hz << " Hz");
    const auto x = sine(c.in_rate, c.hz, 1.0, 0.5, 0.3);
    Resampler r(c.in_rate, c.out_rate, 1);
    const auto y = convert(r, x, 512);
    // Away from the edges, where the signal starts and stops abruptly.
    const std::size_t from = static_cast<std::size_t>(c.out_rate / 20), to = y.size() - from;
    const auto fit = fit_tone(y, c.out_rate, c.hz, from, to);
    CHECK(fit.amplitude == Approx(0.5).epsilon(0.002));  // within 0.02 dB
    CHECK(fit.residual_rms < 1e-3);                      // nothing else: no other frequency, no aliases
    // The same check at a slightly wrong frequency fails: the fit is sensitive to the pitch.
    CHECK(fit_tone(y, c.out_rate, c.hz * 1.01, from, to).residual_rms > 0.1);
  }
}

TEST_CASE("what lies above the new Nyquist frequency is removed, not folded back", "[audio][resampler]") {
  // 10 kHz at 44.1 kHz would alias to 6 kHz at 16 kHz.
  const auto x = sine(44100, 10000.0, 1.0, 0.5);
  Resampler r(44100, 16000, 1);
  const auto y = convert(r, x, 441);
  CHECK(rms(y, 800, y.size() - 800) < 0.5 / std::sqrt(2.0) * 1e-3);  // below -60 dB
}

TEST_CASE("channels stay apart and a constant passes unchanged", "[audio][resampler]") {
  std::vector<float> stereo;
  const auto left = sine(48000, 1000.0, 0.5, 0.8);
  for (float s : left) {
    stereo.push_back(s);
    stereo.push_back(0.25f);
  }
  Resampler r(48000, 16000, 2);
  const auto y = convert(r, stereo, 480);
  REQUIRE(y.size() == 2 * 8000);
  std::vector<float> l, rr;
  for (std::size_t i = 0; i < y.size(); i += 2) {
    l.push_back(y[i]);
    rr.push_back(y[i + 1]);
  }
  CHECK(fit_tone(l, 16000, 1000.0, 800, 7200).amplitude == Approx(0.8).epsilon(0.002));
  for (std::size_t i = 800; i < 7200; ++i) REQUIRE(rr[i] == Approx(0.25f).margin(1e-5));
}

TEST_CASE("the resampler refuses bad rates and hopeless ratios", "[audio][resampler]") {
  CHECK_THROWS_WITH(Resampler(0, 16000, 1), Catch::Contains("rates must be positive"));
  CHECK_THROWS_WITH(Resampler(16000, 16000, 0), Catch::Contains("channels"));
  CHECK_THROWS_WITH(Resampler(44101, 16000, 1), Catch::Contains("filter bank"));
  CHECK(Resampler(16000, 16000, 1).passthrough());
}
