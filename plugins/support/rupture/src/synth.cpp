// The synthetic rupture data set (docs/rupture.md, "The synthetic data set"). Every number
// here is a choice for a plausible, learnable but not trivial set, not a measurement of real
// ruptures.
#include "vita_rupture/synth.hpp"

#include "random.hpp"

#include <vita_speech/egemaps.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <stdexcept>
#include <string>

namespace vita::rupture {

namespace {

namespace sp = vita::speech;

// Face columns: intensities 0..16 (AU01 AU02 AU04 AU05 AU06 AU07 AU09 AU10 AU12 AU14 AU15
// AU17 AU20 AU23 AU25 AU26 AU45), presences 17..34 in the same order with AU28 at 33.
enum Au : std::size_t {
  au01,
  au02,
  au04,
  au05,
  au06,
  au07,
  au09,
  au10,
  au12,
  au14,
  au15,
  au17,
  au20,
  au23,
  au25,
  au26,
  au45,
  kAus
};
inline constexpr std::size_t kAu28Presence = 17 + 16;

// Per audio column: the range a value is kept in and the spread between rows of one second.
struct Range {
  double lo, hi, row_sd;
};
const std::array<Range, kAudioFeatures>& audio_ranges() {
  static const std::array<Range, kAudioFeatures> r = {{
      {0, 4.5, 0.05},       // Loudness_sma3
      {-40, 10, 1.0},       // alphaRatio_sma3 (dB)
      {-10, 45, 1.5},       // hammarbergIndex_sma3 (dB)
      {-0.2, 0.3, 0.005},   // slope0-500_sma3 (dB/Hz)
      {-0.1, 0.05, 0.002},  // slope500-1500_sma3 (dB/Hz)
      {0, 4, 0.05},         // spectralFlux_sma3
      {-10, 60, 1.5},       // mfcc1..4_sma3
      {-40, 40, 1.5},      {-50, 40, 1.5}, {-50, 40, 1.5},
      {0, 55, 0.5},     // F0semitoneFrom27.5Hz_sma3nz (a voiced-frame share times F0)
      {0, 0.3, 0.002},  // jitterLocal_sma3nz (ratio)
      {0, 6.02, 0.05},  // shimmerLocaldB_sma3nz (dB, at most 20 log10 2)
      {-10, 25, 0.4},   // HNRdBACF_sma3nz (dB)
      {-30, 30, 0.8},   // logRelF0-H1-H2_sma3nz (dB)
      {-30, 50, 1.0},   // logRelF0-H1-A3_sma3nz (dB)
      {200, 1200, 20},  // F1frequency_sma3nz (Hz, not voicing-gated)
      {50, 800, 15},    // F1bandwidth_sma3nz (Hz)
      {-201, 10, 2},    // F1amplitudeLogRelF0_sma3nz (dB; -201 in unvoiced frames)
      {800, 2800, 30},  // F2
      {50, 900, 15},       {-201, 10, 2},  {1800, 3800, 40},  // F3
      {50, 1000, 15},      {-201, 10, 2},
  }};
  return r;
}

struct Subject {
  double f0, loudness, talkative, formant, jitter, shimmer, hnr, h1h2, h1a3, alpha, hammarberg, flux;
  std::array<double, 4> mfcc;
  std::array<double, 3> amplitude;  // F1-F3 levels relative to F0 (dB)
  std::array<double, kAus> neutral;
  double smiles, blinks;
};

Subject make_subject(detail::Random& g) {
  Subject s;
  s.f0 = std::clamp(g.normal(29, 5), 18.0, 40.0);  // ~100-280 Hz
  s.loudness = g.uniform(0.5, 1.4);
  s.talkative = g.uniform(0.45, 0.75);
  s.formant = 1.0 + (s.f0 - 29) * 0.01;  // higher voices, shorter tracts
  s.jitter = g.uniform(0.01, 0.04);
  s.shimmer = g.uniform(0.6, 1.8);
  s.hnr = g.uniform(3, 12);
  s.h1h2 = g.uniform(-2, 10);
  s.h1a3 = g.uniform(5, 25);
  s.alpha = g.uniform(-18, -8);
  s.hammarberg = g.uniform(12, 25);
  s.flux = g.uniform(0.3, 1.0);
  s.mfcc = {g.uniform(22, 38), g.uniform(-5, 15), g.uniform(-15, 5), g.uniform(-10, 10)};
  s.amplitude = {g.uniform(-12, -2), g.uniform(-25, -8), g.uniform(-35, -15)};
  for (auto& n : s.neutral) n = g.uniform(0, 0.5);
  s.neutral[au45] = g.uniform(0.2, 0.6);
  s.smiles = g.uniform(0.01, 0.04);
  s.blinks = g.uniform(0.15, 0.4);
  return s;
}

enum class AudioSign { none, silence, pitch_up, pitch_down };
enum class FaceSign { none, brows_up, frown, lips, gaze_away };

struct Rupture {
  int start = 0, length = 3;
  AudioSign audio = AudioSign::none;
  FaceSign face = FaceSign::none;
  double strength = 1;
};

std::vector<Rupture> place_ruptures(detail::Random& g, int seconds, double minutes) {
  const int wanted = std::max(1, static_cast<int>(std::lround(minutes / 10.0 * g.between(2, 4))));
  std::vector<Rupture> out;
  for (int tries = 0; tries < 200 && static_cast<int>(out.size()) < wanted; ++tries) {
    Rupture r;
    r.length = g.between(2, 4);
    const int margin = std::min(10, std::max(0, (seconds - r.length) / 4));
    if (seconds - r.length - 2 * margin < 1) break;
    r.start = margin + static_cast<int>(g.below(static_cast<std::uint64_t>(seconds - r.length - 2 * margin)));
    bool clear = true;
    for (const auto& o : out) clear &= r.start + r.length + 20 <= o.start || o.start + o.length + 20 <= r.start;
    if (!clear) continue;
    if (g.chance(0.75)) r.audio = static_cast<AudioSign>(g.between(1, 3));
    if (g.chance(0.75)) r.face = static_cast<FaceSign>(g.between(1, 4));
    if (r.audio == AudioSign::none && r.face == FaceSign::none) r.audio = AudioSign::silence;
    r.strength = g.uniform(0.7, 1.5);
    out.push_back(r);
  }
  std::sort(out.begin(), out.end(), [](const Rupture& a, const Rupture& b) { return a.start < b.start; });
  return out;
}

// Short events of ordinary conversation that look like parts of the signatures.
struct Event {
  int left = 0;
  double size = 0;
};
void tick(Event& e, detail::Random& g, double p, int lo, int hi, double size_lo, double size_hi) {
  if (e.left > 0) {
    --e.left;
  } else if (g.chance(p)) {
    e.left = g.between(lo, hi) - 1;
    e.size = g.uniform(size_lo, size_hi);
    return;
  }
  if (e.left == 0) e.size = 0;
}

Recording make_recording(const SynthOptions& o, const Subject& subj, const std::string& subject, const std::string& id,
                         detail::Random& g) {
  const int seconds = std::max(1, static_cast<int>(std::lround(o.minutes * 60)));
  const auto ruptures = place_ruptures(g, seconds, o.minutes);
  // The camera loses the face: sometimes for a stretch, rarely for the whole recording.
  int lost_from = -1, lost_to = -1;
  if (g.chance(0.04)) {
    lost_from = 0, lost_to = seconds;
  } else if (g.chance(0.3)) {
    const int len = g.between(5, 40);
    lost_from = static_cast<int>(g.below(static_cast<std::uint64_t>(std::max(1, seconds - len))));
    lost_to = lost_from + len;
  }

  const auto rows = static_cast<std::size_t>(seconds) * static_cast<std::size_t>(o.rows_per_second);
  Recording rec;
  rec.id = id;
  rec.subject = subject;
  rec.audio = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(kAudioFeatures));
  rec.face = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(kFaceFeatures));

  bool speaking = g.chance(subj.talkative);
  double prosody = 0;
  std::array<double, kAudioFeatures> drift{};
  std::array<double, kAus> au_noise{};
  Event smile, emphasis, frown, press, look_away;
  std::size_t row = 0;
  for (int t = 0; t < seconds; ++t) {
    // Turn-taking: speaking about 6 s at a time, pauses (the robot's turn) shorter or longer.
    if (speaking ? g.chance(1.0 / 6.0) : g.chance(subj.talkative / 3.5)) speaking = !speaking;
    double voiced = speaking ? std::clamp(g.normal(0.6, 0.12), 0.2, 0.95) : std::clamp(g.normal(0.03, 0.03), 0.0, 0.15);
    prosody = 0.85 * prosody + g.normal(0, 0.3);
    for (auto& d : drift) d = 0.7 * d + g.normal(0, 0.3);
    tick(smile, g, subj.smiles, 2, 5, 1.0, 2.5);
    tick(emphasis, g, speaking ? 0.02 : 0.005, 1, 2, 0.8, 1.8);
    tick(frown, g, 0.01, 1, 3, 0.8, 1.8);
    tick(press, g, 0.01, 1, 3, 0.6, 1.5);
    tick(look_away, g, 0.01, 1, 3, 0.5, 1.2);

    const Rupture* r = nullptr;
    for (const auto& c : ruptures)
      if (t >= c.start && t < c.start + c.length) r = &c;
    const double s = r ? r->strength : 0;
    double pitch_shift = 0, loud_factor = 1;
    if (r && r->audio == AudioSign::silence) voiced = std::clamp(g.normal(0.02, 0.02), 0.0, 0.08);
    if (r && r->audio == AudioSign::pitch_up) pitch_shift = 4.5 * s, loud_factor = 1 + 0.8 * s;
    if (r && r->audio == AudioSign::pitch_down) pitch_shift = -4.0 * s, loud_factor = 1 - 0.45 * s;
    if (r && r->audio != AudioSign::silence && r->audio != AudioSign::none) voiced = std::max(voiced, 0.6);

    // The second's audio: per-second means of the frames, so the voiced-only columns are the
    // voiced share times their voiced value (and -201 for the unvoiced share of the levels).
    std::array<double, kAudioFeatures> a{};
    const double v = voiced, u = 1 - voiced;
    const double loud = subj.loudness * std::exp(0.25 * prosody + 0.05 * drift[0]) * loud_factor;
    a[sp::loudness] = 0.06 + 0.01 * std::abs(drift[0]) + v * loud;
    a[sp::alpha_ratio] = v * (subj.alpha + 1.2 * drift[1]) + u * (-6 + 1.5 * drift[1]);
    a[sp::hammarberg_index] = v * (subj.hammarberg + 2 * drift[2]) + u * (10 + 2 * drift[2]);
    a[sp::slope_0_500] = v * (0.05 + 0.01 * drift[3]) + u * (0.01 + 0.005 * drift[3]);
    a[sp::slope_500_1500] = v * (-0.015 + 0.004 * drift[4]) + u * (-0.004 + 0.002 * drift[4]);
    a[sp::spectral_flux] = 0.04 + v * subj.flux * loud / subj.loudness * (1 + 0.1 * drift[5]);
    for (int m = 0; m < 4; ++m) {
      const std::size_t col = sp::mfcc1 + static_cast<std::size_t>(m);
      a[col] = v * (subj.mfcc[static_cast<std::size_t>(m)] + 2.5 * drift[col]) + u * (12 - 4 * m + 2 * drift[col]);
    }
    a[sp::f0_semitone] = v * (subj.f0 + 1.2 * prosody + pitch_shift + 0.4 * drift[10]);
    a[sp::jitter_local] = v * std::max(0.002, subj.jitter + 0.004 * drift[11] + (r && pitch_shift ? 0.01 * s : 0));
    a[sp::shimmer_local_db] = v * std::max(0.1, subj.shimmer + 0.15 * drift[12]);
    a[sp::hnr_db] = v * (subj.hnr + 1.0 * drift[13]);
    a[sp::h1_h2] = v * (subj.h1h2 + 1.5 * drift[14]);
    a[sp::h1_a3] = v * (subj.h1a3 + 2.0 * drift[15]);
    const std::array<double, 3> formant = {550, 1650, 2750}, width = {180, 250, 350};
    for (std::size_t f = 0; f < 3; ++f) {
      const std::size_t freq = sp::f1_frequency + 3 * f;
      a[freq] = v * subj.formant * (formant[f] + 40 * drift[freq]) + u * (formant[f] * 1.15 + 60 * drift[freq]);
      a[freq + 1] = width[f] * (1 + 0.15 * drift[freq + 1]) + u * 80;
      a[freq + 2] = v * (subj.amplitude[f] + 2 * drift[freq + 2]) + u * sp::kUnvoicedLogRel;
    }

    // The second's face: the neutral face, the mouth moving with speech, ordinary events and
    // the rupture's facial signature.
    std::array<double, kAus> au{};
    for (std::size_t j = 0; j < kAus; ++j) {
      au_noise[j] = 0.6 * au_noise[j] + g.normal(0, 0.12);
      au[j] = subj.neutral[j] + au_noise[j];
    }
    au[au25] += 1.6 * v;
    au[au26] += 1.0 * v;
    au[au10] += 0.3 * v;
    au[au06] += 0.7 * smile.size;
    au[au12] += smile.size;
    au[au01] += emphasis.size;
    au[au02] += 0.8 * emphasis.size;
    au[au04] += frown.size;
    au[au23] += press.size;
    au[au15] += 0.6 * press.size;
    if (g.chance(subj.blinks)) au[au45] += g.uniform(0.8, 2.0);
    double damp = 1 - 0.3 * look_away.size;
    au[au45] += look_away.size;
    bool lip_suck = false;
    if (r) {
      switch (r->face) {
        case FaceSign::brows_up: au[au01] += 2.5 * s, au[au02] += 2.0 * s, au[au05] += 1.0 * s; break;
        case FaceSign::frown: au[au04] += 2.5 * s, au[au07] += 1.3 * s; break;
        case FaceSign::lips:
          au[au15] += 1.8 * s, au[au23] += 1.8 * s, au[au17] += 1.3 * s, au[au14] += 1.0 * s;
          lip_suck = g.chance(0.5);
          break;
        case FaceSign::gaze_away: au[au45] += 2.2 * s, damp = std::min(damp, 1 - 0.45 * s); break;
        case FaceSign::none: break;
      }
    }
    for (std::size_t j = 0; j < kAus; ++j)
      if (j != au45) au[j] *= damp;

    const bool face_lost = t >= lost_from && t < lost_to;
    for (int k = 0; k < o.rows_per_second; ++k, ++row) {
      const auto i = static_cast<Eigen::Index>(row);
      rec.time_s.push_back(t + static_cast<double>(k) / o.rows_per_second);
      rec.label.push_back(r ? 1 : 0);
      rec.has_audio.push_back(1);
      rec.has_face.push_back(face_lost ? 0 : 1);
      const double spread = o.rows_per_second > 1 ? 1.0 : 0.0;  // rows of one second differ a little
      for (std::size_t j = 0; j < kAudioFeatures; ++j) {
        const Range& range = audio_ranges()[j];
        rec.audio(i, static_cast<Eigen::Index>(j)) =
            std::clamp(a[j] + spread * g.normal(0, range.row_sd), range.lo, range.hi);
      }
      if (face_lost) continue;
      for (std::size_t j = 0; j < kAus; ++j) {
        const double value = std::clamp(au[j] + spread * g.normal(0, 0.1), 0.0, 5.0);
        rec.face(i, static_cast<Eigen::Index>(j)) = value;
        // OpenFace's presence classifier, seen as a noisy threshold of the intensity.
        const std::size_t presence = 17 + j + (j == au45 ? 1 : 0);
        rec.face(i, static_cast<Eigen::Index>(presence)) = value + g.normal(0, 0.25) > 1.0 ? 1 : 0;
      }
      rec.face(i, static_cast<Eigen::Index>(kAu28Presence)) = g.chance(lip_suck ? 0.7 : 0.02) ? 1 : 0;
    }
  }
  return rec;
}

std::string two_digits(int n) { return (n < 10 ? "0" : "") + std::to_string(n); }

}  // namespace

std::vector<Recording> synthesize(const SynthOptions& o) {
  if (o.recordings < 1) throw std::invalid_argument("synthetic set: recordings must be at least 1");
  if (!(o.minutes > 0) || o.minutes > 24 * 60)
    throw std::invalid_argument("synthetic set: minutes must be in (0, 1440]");
  if (o.subjects < 1) throw std::invalid_argument("synthetic set: subjects must be at least 1");
  if (o.rows_per_second < 1 || o.rows_per_second > 100)
    throw std::invalid_argument("synthetic set: rows_per_second must be in [1, 100]");
  std::vector<Subject> subjects;
  for (int s = 0; s < o.subjects; ++s) {
    // Streams of their own per subject and per recording (the constructor mixes the seed again).
    detail::Random g(detail::Random::mix(o.seed) + 1000 + static_cast<std::uint64_t>(s));
    subjects.push_back(make_subject(g));
  }
  std::vector<Recording> out;
  for (int n = 0; n < o.recordings; ++n) {
    const int s = n % o.subjects;
    const std::string subject = "s" + two_digits(s + 1);
    const std::string id = subject + "-r" + std::to_string(n / o.subjects + 1);
    detail::Random g(detail::Random::mix(o.seed) + 1000000 + static_cast<std::uint64_t>(n));
    out.push_back(make_recording(o, subjects[static_cast<std::size_t>(s)], subject, id, g));
  }
  // In file-name order, as load_directory reads them back.
  std::sort(out.begin(), out.end(),
            [](const Recording& a, const Recording& b) { return a.id + ".csv" < b.id + ".csv"; });
  return out;
}

std::size_t write_synthetic(const SynthOptions& o, const std::filesystem::path& dir) {
  const auto recordings = synthesize(o);
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw std::runtime_error(dir.string() + ": cannot be created: " + ec.message());
  for (const auto& rec : recordings) write_recording(rec, dir / (rec.id + ".csv"));
  std::ofstream readme(dir / "README.md", std::ios::trunc);
  readme << "# A synthetic interaction-rupture data set\n\n"
         << "Written by `vita rupture-data synth` (seed " << o.seed << ", " << o.recordings << " recordings of "
         << o.minutes << " min, " << o.subjects << " subjects, " << o.rows_per_second
         << " row(s) per second). These recordings are synthetic: generated, not recorded, and not a model of "
            "real ruptures. They have the paper's shape and made-up temporal signatures for tests and demos; "
            "VITA's docs/rupture.md describes the format and the signatures.\n";
  if (!readme) throw std::runtime_error((dir / "README.md").string() + ": cannot be written");
  return recordings.size();
}

}  // namespace vita::rupture
