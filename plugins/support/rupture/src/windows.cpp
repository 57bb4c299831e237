// Resampling to 1 s and sliding windows (docs/rupture.md, "Pre-processing").
#include "vita_rupture/windows.hpp"

#include <cmath>
#include <stdexcept>

namespace vita::rupture {

Seconds resample(const Recording& rec) {
  Seconds s;
  s.recording = rec.id;
  s.subject = rec.subject;
  if (rec.rows() == 0) return s;
  s.start_s = static_cast<long long>(std::floor(rec.time_s.front()));
  const auto last = static_cast<long long>(std::floor(rec.time_s.back()));
  const auto n = static_cast<std::size_t>(last - s.start_s + 1);
  s.audio = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n), rec.audio.cols());
  s.face = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n), rec.face.cols());
  s.covered.assign(n, 0);
  s.has_audio.assign(n, 0);
  s.has_face.assign(n, 0);
  s.label.assign(n, 0);
  std::vector<double> audio_rows(n, 0), face_rows(n, 0);
  for (std::size_t i = 0; i < rec.rows(); ++i) {
    const auto k = static_cast<std::size_t>(static_cast<long long>(std::floor(rec.time_s[i])) - s.start_s);
    const auto row = static_cast<Eigen::Index>(i), sec = static_cast<Eigen::Index>(k);
    s.covered[k] = 1;
    if (rec.label[i]) s.label[k] = 1;
    if (rec.has_audio[i]) s.audio.row(sec) += rec.audio.row(row), audio_rows[k] += 1;
    if (rec.has_face[i]) s.face.row(sec) += rec.face.row(row), face_rows[k] += 1;
  }
  for (std::size_t k = 0; k < n; ++k) {
    const auto sec = static_cast<Eigen::Index>(k);
    if (audio_rows[k] > 0) s.audio.row(sec) /= audio_rows[k], s.has_audio[k] = 1;
    if (face_rows[k] > 0) s.face.row(sec) /= face_rows[k], s.has_face[k] = 1;
  }
  return s;
}

void WindowOptions::check() const {
  if (length_s < 1) throw std::invalid_argument("window length_s must be at least 1, got " + std::to_string(length_s));
  if (overlap_s < 0 || overlap_s >= length_s)
    throw std::invalid_argument("window overlap_s must be in [0, length_s), got " + std::to_string(overlap_s) +
                                " for length_s " + std::to_string(length_s));
  if (min_positive_s < 1 || min_positive_s > length_s)
    throw std::invalid_argument("window min_positive_s must be in [1, length_s], got " +
                                std::to_string(min_positive_s));
}

std::size_t window_count(std::size_t seconds, const WindowOptions& options) {
  options.check();
  const auto length = static_cast<std::size_t>(options.length_s);
  if (seconds < length) return 0;
  return (seconds - length) / static_cast<std::size_t>(options.stride_s()) + 1;
}

namespace {

// One modality of the window [from, from + length): the seconds that have it, the others
// filled from the nearest that does (the earlier on a tie). False when fewer than half have it.
bool fill(const Eigen::MatrixXd& source, const std::vector<char>& present, std::size_t from, std::size_t length,
          Eigen::MatrixXd& out) {
  out = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(length), source.cols());
  std::size_t have = 0;
  for (std::size_t t = 0; t < length; ++t) have += present[from + t] ? 1 : 0;
  if (2 * have < length) return false;
  for (std::size_t t = 0; t < length; ++t) {
    std::size_t pick = from + t;
    for (std::size_t d = 1; !present[pick]; ++d) {
      if (t >= d && present[from + t - d]) {
        pick = from + t - d;
      } else if (t + d < length && present[from + t + d]) {
        pick = from + t + d;
      }
    }
    out.row(static_cast<Eigen::Index>(t)) = source.row(static_cast<Eigen::Index>(pick));
  }
  return true;
}

}  // namespace

std::vector<Window> make_windows(const Seconds& s, const WindowOptions& options) {
  options.check();
  const auto length = static_cast<std::size_t>(options.length_s);
  const auto stride = static_cast<std::size_t>(options.stride_s());
  std::vector<Window> out;
  std::size_t k = 0;
  while (k < s.size()) {
    if (!s.covered[k]) {
      ++k;
      continue;
    }
    std::size_t end = k;  // the run of covered seconds [k, end)
    while (end < s.size() && s.covered[end]) ++end;
    const std::size_t count = window_count(end - k, options);
    for (std::size_t w = 0; w < count; ++w) {
      const std::size_t from = k + w * stride;
      Window win;
      win.subject = s.subject;
      win.recording = s.recording;
      win.start_s = static_cast<double>(s.start_s + static_cast<long long>(from));
      win.has_audio = fill(s.audio, s.has_audio, from, length, win.audio);
      win.has_face = fill(s.face, s.has_face, from, length, win.face);
      int positive = 0;
      for (std::size_t t = 0; t < length; ++t) positive += s.label[from + t];
      win.label = positive >= options.min_positive_s ? 1 : 0;
      out.push_back(std::move(win));
    }
    k = end;
  }
  return out;
}

std::vector<Window> make_windows(const std::vector<Recording>& recordings, const WindowOptions& options) {
  std::vector<Window> all;
  for (const auto& rec : recordings) {
    auto windows = make_windows(resample(rec), options);
    all.insert(all.end(), std::make_move_iterator(windows.begin()), std::make_move_iterator(windows.end()));
  }
  return all;
}

std::vector<Eigen::MatrixXd> sequences(const std::vector<Window>& windows, const std::vector<std::size_t>& which,
                                       Inputs inputs) {
  std::vector<Eigen::MatrixXd> out;
  out.reserve(which.size());
  for (auto i : which) {
    const Window& w = windows.at(i);
    if (inputs == Inputs::audio) {
      out.push_back(w.audio);
    } else if (inputs == Inputs::face) {
      out.push_back(w.face);
    } else {
      Eigen::MatrixXd both(w.audio.rows(), w.audio.cols() + w.face.cols());
      both << w.audio, w.face;
      out.push_back(std::move(both));
    }
  }
  return out;
}

std::vector<int> labels_of(const std::vector<Window>& windows) {
  std::vector<int> labels;
  labels.reserve(windows.size());
  for (const auto& w : windows) labels.push_back(w.label);
  return labels;
}

std::vector<std::string> subjects_of(const std::vector<Window>& windows) {
  std::vector<std::string> subjects;
  subjects.reserve(windows.size());
  for (const auto& w : windows) subjects.push_back(w.subject);
  return subjects;
}

}  // namespace vita::rupture
