// Per-second and per-turn summaries of the LLD contours (summary.hpp).
#include <vita_speech/summary.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace vita::speech {

namespace {

struct Moments {
  double mean = 0, stddev = 0;
};
Moments moments(const std::vector<double>& v) {
  if (v.empty()) return {};
  double sum = 0, sq = 0;
  for (const double x : v) {
    sum += x;
    sq += x * x;
  }
  const auto n = static_cast<double>(v.size());
  const double mean = sum / n;
  return {mean, std::sqrt(std::max(0.0, sq / n - mean * mean))};
}

}  // namespace

void SecondSummarizer::add(const LldFrame& frame, std::vector<SecondSummary>& out) {
  const auto second = static_cast<std::int64_t>(std::floor(frame.t_s + 1e-9));
  if (second != second_ && frames_ > 0) close(out);
  second_ = second;
  ++frames_;
  if (frame.voiced) ++voiced_;
  for (std::size_t i = 0; i < sum_.size(); ++i) {
    sum_[i] += frame.values[i];
    sum_sq_[i] += frame.values[i] * frame.values[i];
    if (frame.voiced) voiced_sum_[i] += frame.values[i];
  }
}

void SecondSummarizer::finish(std::vector<SecondSummary>& out) {
  if (frames_ > 0) close(out);
}

void SecondSummarizer::close(std::vector<SecondSummary>& out) {
  SecondSummary s;
  s.second = second_;
  s.frames = frames_;
  s.voiced = voiced_;
  const auto n = static_cast<double>(frames_);
  for (std::size_t i = 0; i < sum_.size(); ++i) {
    s.mean[i] = sum_[i] / n;
    s.stddev[i] = std::sqrt(std::max(0.0, sum_sq_[i] / n - s.mean[i] * s.mean[i]));
    s.voiced_mean[i] = voiced_ > 0 ? voiced_sum_[i] / voiced_ : 0.0;
  }
  out.push_back(s);
  frames_ = voiced_ = 0;
  sum_.fill(0.0);
  sum_sq_.fill(0.0);
  voiced_sum_.fill(0.0);
}

const std::vector<std::string>& second_feature_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n = {"t_s", "frames", "voiced_fraction"};
    for (const auto& name : lld_names()) n.push_back(name);
    for (int c = 0; c < kLldCount; ++c)
      if (voiced_only(c)) n.push_back(lld_names()[static_cast<std::size_t>(c)] + "_voicedMean");
    for (const auto& name : lld_names()) n.push_back(name + "_stddev");
    return n;
  }();
  return names;
}

std::vector<double> second_feature_values(const SecondSummary& s) {
  std::vector<double> v = {static_cast<double>(s.second), static_cast<double>(s.frames),
                           s.frames > 0 ? static_cast<double>(s.voiced) / s.frames : 0.0};
  for (const double x : s.mean) v.push_back(x);
  for (int c = 0; c < kLldCount; ++c)
    if (voiced_only(c)) v.push_back(s.voiced_mean[static_cast<std::size_t>(c)]);
  for (const double x : s.stddev) v.push_back(x);
  return v;
}

double percentile(std::vector<double>& values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double pos = std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(values.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const auto hi = std::min(lo + 1, values.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return values[lo] * (1.0 - frac) + values[hi] * frac;
}

double TurnSummary::value(const std::string& name) const {
  for (const auto& [n, v] : features)
    if (n == name) return v;
  throw std::out_of_range("turn summary has no feature named '" + name + "'");
}

TurnSummary summarise_turn(const std::vector<LldFrame>& frames, double start_s, double end_s) {
  TurnSummary t;
  t.start_s = start_s;
  t.end_s = end_s;
  const double centre = static_cast<double>(kShortFrame) / 2.0 / kRate;  // 10 ms into the frame
  std::vector<const LldFrame*> in;
  for (const auto& f : frames)
    if (f.t_s + centre >= start_s && f.t_s + centre <= end_s) in.push_back(&f);
  t.frames = static_cast<int>(in.size());
  const double duration = std::max(0.0, end_s - start_s);
  auto add = [&](const std::string& name, double v) { t.features.emplace_back(name, v); };

  // Means and coefficients of variation: the _sma3nz columns over voiced frames (eGeMAPS'
  // functionals read the voiced-only formant level too), the others over every frame.
  for (int c = 0; c < kLldCount; ++c) {
    const auto i = static_cast<std::size_t>(c);
    std::vector<double> v;
    for (const auto* f : in)
      if (!smoothed_nonzero(c) || f->voiced) v.push_back(f->values[i]);
    const auto m = moments(v);
    add(lld_names()[i] + "_amean", m.mean);
    add(lld_names()[i] + "_stddevNorm", m.mean != 0 ? m.stddev / std::abs(m.mean) : 0.0);
  }
  for (const int c : {static_cast<int>(f0_semitone), static_cast<int>(loudness)}) {
    const auto i = static_cast<std::size_t>(c);
    std::vector<double> v;
    for (const auto* f : in)
      if (c == loudness || f->voiced) v.push_back(f->values[i]);
    const double p20 = percentile(v, 20), p50 = percentile(v, 50), p80 = percentile(v, 80);
    add(lld_names()[i] + "_percentile20.0", p20);
    add(lld_names()[i] + "_percentile50.0", p50);
    add(lld_names()[i] + "_percentile80.0", p80);
    add(lld_names()[i] + "_pctlrange0-2", p80 - p20);
  }

  // Voiced and unvoiced segments (runs of frames) inside the turn.
  std::vector<double> voiced_runs, unvoiced_runs;
  int run = 0;
  bool run_voiced = false;
  for (std::size_t k = 0; k <= in.size(); ++k) {
    const bool at_end = k == in.size();
    if (!at_end && in[k]->voiced) ++t.voiced;
    if (at_end || (run > 0 && in[k]->voiced != run_voiced)) {
      if (run > 0) (run_voiced ? voiced_runs : unvoiced_runs).push_back(run * static_cast<double>(kHop) / kRate);
      run = 0;
    }
    if (!at_end) {
      run_voiced = in[k]->voiced;
      ++run;
    }
  }
  const auto vm = moments(voiced_runs), um = moments(unvoiced_runs);
  add("VoicedSegmentsPerSec", duration > 0 ? static_cast<double>(voiced_runs.size()) / duration : 0.0);
  add("MeanVoicedSegmentLengthSec", vm.mean);
  add("StddevVoicedSegmentLengthSec", vm.stddev);
  add("MeanUnvoicedSegmentLength", um.mean);
  add("StddevUnvoicedSegmentLength", um.stddev);
  add("voicedFraction", t.frames > 0 ? static_cast<double>(t.voiced) / t.frames : 0.0);
  add("duration_s", duration);
  return t;
}

}  // namespace vita::speech
