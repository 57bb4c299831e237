// The eGeMAPS low-level descriptors (vita_speech/egemaps.hpp) on synthetic signals whose
// answers are known from how they were made, and on openSMILE's own documented test vector.
#include "signals.hpp"

#include <vita_speech/egemaps.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

using namespace vita::speech;

namespace {

// Mean of one column over frames [from, to) of a run, optionally voiced frames only.
double mean_of(const std::vector<LldFrame>& frames, int column, std::size_t from = 5, std::size_t to = 0,
               bool voiced = false) {
  if (to == 0 || to > frames.size()) to = frames.size() - 2;
  double sum = 0;
  int n = 0;
  for (std::size_t i = from; i < to; ++i) {
    if (voiced && !frames[i].voiced) continue;
    sum += frames[i].values[static_cast<std::size_t>(column)];
    ++n;
  }
  REQUIRE(n > 0);
  return sum / n;
}

double voiced_fraction(const std::vector<LldFrame>& frames) {
  return static_cast<double>(std::count_if(frames.begin(), frames.end(), [](const LldFrame& f) { return f.voiced; })) /
         static_cast<double>(frames.size());
}

}  // namespace

TEST_CASE("the LLD names and order are openSMILE's eGeMAPSv02 LLD CSV columns", "[speech_features][egemaps]") {
  const auto& n = lld_names();
  REQUIRE(n.size() == 25);
  CHECK(n[0] == "Loudness_sma3");
  CHECK(n[5] == "spectralFlux_sma3");
  CHECK(n[10] == "F0semitoneFrom27.5Hz_sma3nz");
  CHECK(n[13] == "HNRdBACF_sma3nz");
  CHECK(n[17] == "F1bandwidth_sma3nz");
  CHECK(n[20] == "F2bandwidth_sma3nz");
  CHECK(n[24] == "F3amplitudeLogRelF0_sma3nz");
  CHECK_FALSE(smoothed_nonzero(mfcc4));
  CHECK(smoothed_nonzero(f0_semitone));
  CHECK(voiced_only(hnr_db));
  CHECK_FALSE(voiced_only(f2_frequency));  // formant frequencies are computed in every frame
}

TEST_CASE("frames are 10 ms apart from t = 0, one per complete 60 ms frame", "[speech_features][egemaps]") {
  const auto frames = extract(speech_test::tone(220.0, 1.0, 0.3));
  // 16000 samples: frames start at 0, 160, ... while 960 samples fit: floor((16000-960)/160)+1.
  REQUIRE(frames.size() == 95);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    CHECK(frames[i].index == static_cast<std::int64_t>(i));
    CHECK(frames[i].t_s == Approx(0.01 * static_cast<double>(i)));
  }
}

TEST_CASE("the same frames whatever the chunking", "[speech_features][egemaps]") {
  const auto x = speech_test::vowel(130.0, {{700, 80}, {1200, 90}, {2600, 120}}, 0.8);
  const auto whole = extract(x);
  LldExtractor streaming;
  std::vector<LldFrame> chunked;
  for (std::size_t i = 0; i < x.size(); i += 37)
    streaming.process(x.data() + i, std::min<std::size_t>(37, x.size() - i), chunked);
  streaming.finish(chunked);
  REQUIRE(chunked.size() == whole.size());
  for (std::size_t i = 0; i < whole.size(); ++i)
    for (int c = 0; c < kLldCount; ++c)
      REQUIRE(chunked[i].values[static_cast<std::size_t>(c)] == whole[i].values[static_cast<std::size_t>(c)]);
}

TEST_CASE("a 220 Hz tone's pitch is 36 semitones above 27.5 Hz", "[speech_features][egemaps][pitch]") {
  CHECK(semitones_from_27_5(220.0) == Approx(36.0));
  CHECK(semitones_from_27_5(27.5 * 2) == Approx(12.0));
  CHECK(semitones_from_27_5(20.0) == 1.0);
  CHECK(semitones_from_27_5(0.0) == 0.0);
  const auto frames = extract(speech_test::tone(220.0, 1.0, 0.3));
  CHECK(voiced_fraction(frames) > 0.95);
  CHECK(mean_of(frames, f0_semitone) == Approx(36.0).margin(0.05));
  // And a low male voice and a child's.
  CHECK(mean_of(extract(speech_test::vowel(95.0, {{600, 80}, {1100, 90}, {2500, 120}}, 0.8)), f0_semitone) ==
        Approx(12.0 * std::log2(95.0 / 27.5)).margin(0.1));
  CHECK(mean_of(extract(speech_test::vowel(310.0, {{900, 80}, {1600, 90}, {3000, 120}}, 0.8)), f0_semitone) ==
        Approx(12.0 * std::log2(310.0 / 27.5)).margin(0.1));
}

TEST_CASE("silence and white noise are unvoiced, the voiced-only columns are 0 there, formant levels -201",
          "[speech_features][egemaps][voicing]") {
  const auto quiet = extract(std::vector<float>(16000, 0.0f));
  CHECK(voiced_fraction(quiet) == 0.0);
  const auto noisy = extract(speech_test::white_noise(2.0, 0.1));
  CHECK(voiced_fraction(noisy) < 0.05);
  for (const auto& f : noisy) {
    if (f.voiced) continue;
    CHECK(f.raw[f0_semitone] == 0.0);
    CHECK(f.raw[hnr_db] == 0.0);
    CHECK(f.raw[jitter_local] == 0.0);
    CHECK(f.raw[f1_amplitude] == kUnvoicedLogRel);
    CHECK(f.raw[f1_frequency] > 0.0);  // formants are computed in every frame, as in openSMILE's LLD CSV
  }
}

TEST_CASE("voicing follows the signal: a fricative-like hiss is unvoiced, vowels between hisses are voiced",
          "[speech_features][egemaps][voicing]") {
  // Hiss: white noise differenced twice (+12 dB per octave, energy mostly above 4 kHz, as /s/).
  auto hiss = speech_test::white_noise(0.3, 0.05, 9);
  for (int pass = 0; pass < 2; ++pass)
    for (std::size_t i = hiss.size() - 1; i > 0; --i) hiss[i] -= hiss[i - 1];
  // hiss, vowel, hiss, vowel, hiss: 0.3 s each.
  std::vector<float> x;
  const auto v = speech_test::vowel(140.0, {{700, 80}, {1200, 90}, {2600, 120}}, 0.3, 0.3);
  for (int part = 0; part < 5; ++part) {
    const auto& piece = part % 2 == 0 ? hiss : v;
    x.insert(x.end(), piece.begin(), piece.end());
  }
  const auto frames = extract(x);
  int voiced_in_hiss = 0, hiss_frames = 0, voiced_in_vowel = 0, vowel_frames = 0;
  for (const auto& f : frames) {
    // Frames whose whole 60 ms window lies inside one part.
    const double start = f.t_s, end = f.t_s + 0.06;
    const int part = static_cast<int>(start / 0.3);
    if (static_cast<int>((end - 1e-9) / 0.3) != part) continue;
    if (part % 2 == 0) {
      ++hiss_frames;
      voiced_in_hiss += f.voiced ? 1 : 0;
    } else {
      ++vowel_frames;
      voiced_in_vowel += f.voiced ? 1 : 0;
    }
  }
  REQUIRE(hiss_frames > 40);
  REQUIRE(vowel_frames > 30);
  CHECK(voiced_in_hiss <= hiss_frames / 20);
  CHECK(voiced_in_vowel >= vowel_frames * 95 / 100);
}

TEST_CASE("HNR: white noise low, a periodic signal high", "[speech_features][egemaps][hnr]") {
  // The definition, on the autocorrelation of a Gaussian-windowed 60 ms frame.
  auto acf_of = [](const std::vector<float>& x) {
    std::vector<double> acf(960, 0.0);
    const double half = 959 / 2.0;
    std::vector<double> w(960);
    for (int n = 0; n < 960; ++n)
      w[static_cast<std::size_t>(n)] =
          std::exp(-0.5 * std::pow((n - half) / (0.4 * half), 2)) * x[static_cast<std::size_t>(n + 1600)];
    for (std::size_t l = 0; l < 960; ++l)
      for (std::size_t i = 0; i + l < 960; ++i) acf[l] += w[i] * w[i + l];
    return acf;
  };
  const double noise_hnr = hnr_from_acf(acf_of(speech_test::white_noise(1.0, 0.1)), 200.0, kRate);
  const double tone_hnr = hnr_from_acf(acf_of(speech_test::harm200()), 200.0, kRate);
  CHECK(noise_hnr < -5.0);
  CHECK(tone_hnr > 10.0);
  // A periodic signal with noise added has an HNR in between, falling as the noise rises.
  auto mixed = [&](double noise_rms) {
    auto x = speech_test::harm200();
    const auto n = speech_test::white_noise(1.0, noise_rms, 3);
    for (std::size_t i = 0; i < x.size(); ++i) x[i] += n[i];
    return mean_of(extract(x), hnr_db, 5, 0, true);
  };
  const double clean = mean_of(extract(speech_test::harm200()), hnr_db);
  const double some = mixed(0.02), more = mixed(0.06);
  CHECK(clean > some);
  CHECK(some > more);
  CHECK(more < 10.0);
}

TEST_CASE("jitter of a jittered pulse train is close to what was put in", "[speech_features][egemaps][jitter]") {
  for (const double j : {0.0, 0.01, 0.03}) {
    INFO("period perturbation +-" << j);
    const auto train = speech_test::pulse_train(150.0, 2.0, j, 0.0);
    const double expected = speech_test::local_perturbation(train.periods);
    const auto frames = extract(train.samples);
    CHECK(voiced_fraction(frames) > 0.9);
    const double measured = mean_of(frames, jitter_local, 5, 0, true);
    if (j == 0.0) CHECK(measured < 0.002);
    else CHECK(measured == Approx(expected).epsilon(0.25));
    // The periods found directly in the waveform.
    const auto periods = find_periods(train.samples.data() + 800, 960, 150.0, kRate);
    CHECK(periods.lengths.size() >= 6);
    for (const double p : periods.lengths) CHECK(p == Approx(kRate / 150.0).epsilon(j + 0.01));
  }
}

TEST_CASE("shimmer of a shimmered pulse train is close to what was put in", "[speech_features][egemaps][shimmer]") {
  for (const double a : {0.0, 0.1, 0.3}) {
    INFO("amplitude perturbation +-" << a);
    const auto train = speech_test::pulse_train(150.0, 2.0, 0.0, a);
    const double expected_db = 20.0 * std::log10(1.0 + speech_test::local_perturbation(train.amplitudes));
    const auto frames = extract(train.samples);
    const double measured = mean_of(frames, shimmer_local_db, 5, 0, true);
    if (a == 0.0) CHECK(measured < 0.05);
    else CHECK(measured == Approx(expected_db).epsilon(0.25));
    CHECK(mean_of(frames, jitter_local, 5, 0, true) < 0.003);  // amplitude changes are not jitter
  }
}

TEST_CASE("formants of a source-filter vowel are where the filter put them", "[speech_features][egemaps][formants]") {
  struct Vowel {
    const char* name;
    double f0;
    std::vector<std::pair<double, double>> formants;
  };
  const std::vector<Vowel> vowels = {{"a", 120, {{730, 90}, {1090, 110}, {2440, 170}}},
                                     {"i", 130, {{270, 60}, {2290, 100}, {3010, 150}}},
                                     {"u", 200, {{300, 60}, {870, 80}, {2240, 120}}}};
  const std::array<int, 3> freq = {f1_frequency, f2_frequency, f3_frequency};
  const std::array<int, 3> bw = {f1_bandwidth, f2_bandwidth, f3_bandwidth};
  for (const auto& v : vowels) {
    INFO("vowel /" << v.name << "/ at " << v.f0 << " Hz");
    const auto x = speech_test::vowel(v.f0, v.formants, 1.0);
    // openSMILE's rule (every root in 50-5450 Hz): F1 is right; a broad tilt pole may come
    // before F2 or F3 (here it does for /i/ and /u/).
    const auto as_opensmile = extract(x);
    CHECK(mean_of(as_opensmile, f1_frequency) == Approx(v.formants[0].first).epsilon(0.08));
    // Roots wider than 1 kHz set aside: all three formants and their bandwidths.
    ExtractorOptions narrow;
    narrow.formant_max_bandwidth_hz = 1000;
    const auto frames = extract(x, narrow);
    for (std::size_t i = 0; i < 3; ++i) {
      INFO("F" << i + 1);
      CHECK(mean_of(frames, freq[i]) == Approx(v.formants[i].first).epsilon(0.05));
      // LPC bandwidths are biased upwards when few harmonics fall in a formant (high F0).
      const double b = mean_of(frames, bw[i]);
      CHECK(b > 0.5 * v.formants[i].second);
      CHECK(b < 3.0 * v.formants[i].second + 30.0);
    }
    // The strongest harmonic near F1 is louder, relative to F0, than the one near F3.
    CHECK(mean_of(frames, f1_amplitude, 5, 0, true) > mean_of(frames, f3_amplitude, 5, 0, true));
  }
}

TEST_CASE("loudness rises with amplitude", "[speech_features][egemaps][loudness]") {
  double previous = -1.0;
  for (const double amp : {0.003, 0.01, 0.03, 0.1, 0.3, 0.9}) {
    INFO("amplitude " << amp);
    const double l =
        mean_of(extract(speech_test::vowel(140.0, {{600, 80}, {1100, 90}, {2500, 120}}, 0.6, amp)), loudness);
    CHECK(l > previous);
    previous = l;
  }
  // A power law: tripling the amplitude multiplies each band's power by 9, its loudness by 9^0.33.
  const double l1 = mean_of(extract(speech_test::tone(1000.0, 0.5, 0.05)), loudness);
  const double l3 = mean_of(extract(speech_test::tone(1000.0, 0.5, 0.15)), loudness);
  CHECK(l3 / l1 == Approx(std::pow(9.0, 0.33)).epsilon(0.02));
  // Silence: every band at openSMILE's floor, weighted: a tiny constant.
  CHECK(mean_of(extract(std::vector<float>(16000, 0.0f)), loudness) < 0.01);
}

TEST_CASE("alpha ratio and Hammarberg index have the signs of the spectral balance",
          "[speech_features][egemaps][spectral]") {
  // Energy mostly below 1 kHz: less above than below (alpha < 0), a strong low peak (Hammarberg > 0).
  const auto low = extract(speech_test::tone(300.0, 0.5, 0.3));
  CHECK(mean_of(low, alpha_ratio) < -20.0);
  CHECK(mean_of(low, hammarberg_index) > 20.0);
  // Energy mostly at 3 kHz: the other way round.
  auto high = speech_test::tone(3000.0, 0.5, 0.3);
  const auto weak = speech_test::tone(300.0, 0.5, 0.01);
  for (std::size_t i = 0; i < high.size(); ++i) high[i] += weak[i];
  const auto hf = extract(high);
  CHECK(mean_of(hf, alpha_ratio) > 20.0);
  CHECK(mean_of(hf, hammarberg_index) < -20.0);
  // Spectral slopes: rising towards a 450 Hz peak, falling away from a 550 Hz one.
  CHECK(mean_of(extract(speech_test::tone(450.0, 0.5, 0.3)), slope_0_500) > 0.0);
  CHECK(mean_of(extract(speech_test::tone(550.0, 0.5, 0.3)), slope_500_1500) < 0.0);
}

TEST_CASE("MFCC: silence gives zeros, a tone does not", "[speech_features][egemaps][mfcc]") {
  const auto quiet = extract(std::vector<float>(8000, 0.0f));
  for (const auto& f : quiet)
    for (const int c : {mfcc1, mfcc2, mfcc3, mfcc4}) CHECK(f.values[static_cast<std::size_t>(c)] == 0.0);
  const auto tone = extract(speech_test::tone(500.0, 0.5, 0.3));
  CHECK(std::abs(mean_of(tone, mfcc1)) > 5.0);
  // Two different tones have different cepstra.
  const auto other = extract(speech_test::tone(3000.0, 0.5, 0.3));
  double distance = 0;
  for (const int c : {mfcc1, mfcc2, mfcc3, mfcc4}) distance += std::abs(mean_of(tone, c) - mean_of(other, c));
  CHECK(distance > 10.0);
}

TEST_CASE("spectral flux is zero on a steady tone and peaks at a step", "[speech_features][egemaps][flux]") {
  std::vector<float> x(8000, 0.0f);
  const auto t = speech_test::tone(1000.0, 0.5, 0.3);
  x.insert(x.end(), t.begin(), t.end());  // the tone starts at 0.5 s
  const auto frames = extract(x);
  std::size_t peak = 0;
  for (std::size_t i = 0; i < frames.size(); ++i)
    if (frames[i].values[spectral_flux] > frames[peak].values[spectral_flux]) peak = i;
  // Frame k's 20 ms window covers [10k, 10k + 20) ms: the step at 500 ms is in frames 49 and 50.
  CHECK(frames[peak].t_s == Approx(0.495).margin(0.021));
  CHECK(frames[peak].values[spectral_flux] > 1.0);
  CHECK(frames[20].values[spectral_flux] == 0.0);  // silence
  CHECK(frames[70].values[spectral_flux] <
        1e-3 * frames[peak].values[spectral_flux]);  // steady tone (hop = 10 periods)
}

TEST_CASE("openSMILE's documented test vector: our values beside SMILExtract 3.0.1's",
          "[speech_features][egemaps][opensmile]") {
  // formats.md 1.7: harmonics of 200 Hz, every row identical. The DSP is our own, so it is
  // compared with tolerances; the formants differ (docs/speech-features.md says why).
  const auto frames = extract(speech_test::harm200());
  REQUIRE(frames.size() == 95);  // openSMILE writes 96 rows: one more, padded, at the end
  const auto& v = frames[40].values;
  CHECK(v[loudness] == Approx(1.671337).epsilon(0.01));
  CHECK(v[alpha_ratio] == Approx(-10.94696).margin(0.1));
  CHECK(v[hammarberg_index] == Approx(19.68324).margin(0.1));
  CHECK(v[slope_0_500] == Approx(0.05795585).margin(0.015));
  CHECK(v[slope_500_1500] == Approx(-0.01346879).margin(0.006));
  CHECK(v[spectral_flux] == 0.0);
  CHECK(v[mfcc1] == Approx(62.62448).margin(0.5));
  CHECK(v[mfcc2] == Approx(-16.09213).margin(0.5));
  CHECK(v[mfcc3] == Approx(-17.75104).margin(0.5));
  CHECK(v[mfcc4] == Approx(21.02391).margin(0.5));
  CHECK(v[f0_semitone] == Approx(34.38433).margin(0.05));
  CHECK(v[jitter_local] < 1e-6);
  CHECK(v[shimmer_local_db] < 1e-6);
  CHECK(v[hnr_db] == Approx(13.41353).margin(0.01));  // the same ACF as openSMILE: agrees to 4 digits
  CHECK(v[h1_h2] == Approx(3.51356).margin(0.05));
}
