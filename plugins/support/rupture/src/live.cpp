// Live windows (live.hpp): the rows are kept as a Recording and each window is cut by
// resample + make_windows over its own seconds, the very code that cuts recordings.
#include "vita_rupture/live.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace vita::rupture {

namespace {

long long second_of(double t) { return static_cast<long long>(std::floor(t)); }

// The rows of `rec` from `first` on (a time-ordered recording's tail).
void drop_before(Recording& rec, std::size_t first) {
  if (first == 0) return;
  const auto keep = static_cast<Eigen::Index>(rec.rows() - first);
  rec.audio = rec.audio.bottomRows(keep).eval();
  rec.face = rec.face.bottomRows(keep).eval();
  const auto cut = static_cast<std::ptrdiff_t>(first);
  rec.time_s.erase(rec.time_s.begin(), rec.time_s.begin() + cut);
  rec.has_audio.erase(rec.has_audio.begin(), rec.has_audio.begin() + cut);
  rec.has_face.erase(rec.has_face.begin(), rec.has_face.begin() + cut);
  rec.label.erase(rec.label.begin(), rec.label.begin() + cut);
}

}  // namespace

LiveWindows::LiveWindows(WindowOptions options, double grace_s, std::string subject, std::string recording)
    : options_(options), grace_s_(grace_s), subject_(std::move(subject)), recording_(std::move(recording)) {
  options_.check();
  if (!(grace_s_ >= 0)) throw std::invalid_argument("grace_s must be >= 0");
  rows_.subject = subject_;
  rows_.id = recording_;
  rows_.audio.resize(0, static_cast<Eigen::Index>(kAudioFeatures));
  rows_.face.resize(0, static_cast<Eigen::Index>(kFaceFeatures));
}

std::vector<Window> LiveWindows::push_audio(double t_s, const Eigen::RowVectorXd& values) {
  return push(true, t_s, values);
}
std::vector<Window> LiveWindows::push_face(double t_s, const Eigen::RowVectorXd& values) {
  return push(false, t_s, values);
}

std::vector<Window> LiveWindows::push(bool audio, double t_s, const Eigen::RowVectorXd& values) {
  const std::size_t expected = audio ? kAudioFeatures : kFaceFeatures;
  if (static_cast<std::size_t>(values.size()) != expected)
    throw std::invalid_argument(std::string(audio ? "audio" : "face") + " vector of " + std::to_string(values.size()) +
                                " values, expected " + std::to_string(expected));
  if (!std::isfinite(t_s) || t_s < 0) throw std::invalid_argument("time must be seconds >= 0");
  double& latest = audio ? latest_audio_ : latest_face_;
  if (t_s < latest)
    throw std::invalid_argument(std::string(audio ? "audio" : "face") + " time goes back: " + std::to_string(t_s) +
                                " after " + std::to_string(latest));
  latest = t_s;
  if (started_ && second_of(t_s) < next_from_) {
    ++late_;
    return cut(false);
  }
  // Into place by time (the two modalities interleave; each is in order by itself).
  const auto at =
      static_cast<std::size_t>(std::upper_bound(rows_.time_s.begin(), rows_.time_s.end(), t_s) - rows_.time_s.begin());
  const auto n = static_cast<Eigen::Index>(rows_.rows());
  const auto i = static_cast<Eigen::Index>(at);
  Eigen::MatrixXd a(n + 1, rows_.audio.cols()), f(n + 1, rows_.face.cols());
  a.topRows(i) = rows_.audio.topRows(i);
  f.topRows(i) = rows_.face.topRows(i);
  a.bottomRows(n - i) = rows_.audio.bottomRows(n - i);
  f.bottomRows(n - i) = rows_.face.bottomRows(n - i);
  a.row(i).setZero();
  f.row(i).setZero();
  (audio ? a : f).row(i) = values;
  rows_.audio = std::move(a);
  rows_.face = std::move(f);
  const auto pos = static_cast<std::ptrdiff_t>(at);
  rows_.time_s.insert(rows_.time_s.begin() + pos, t_s);
  rows_.has_audio.insert(rows_.has_audio.begin() + pos, audio ? 1 : 0);
  rows_.has_face.insert(rows_.has_face.begin() + pos, audio ? 0 : 1);
  rows_.label.insert(rows_.label.begin() + pos, 0);
  if (!started_) {
    started_ = true;
    next_from_ = second_of(rows_.time_s.front());
  }
  return cut(false);
}

std::vector<Window> LiveWindows::finish() { return cut(true); }

std::vector<Window> LiveWindows::cut(bool at_end) {
  std::vector<Window> out;
  const auto length = static_cast<long long>(options_.length_s);
  while (started_ && rows_.rows() > 0) {
    const long long end = next_from_ + length;  // the window [next_from_, end) in seconds
    // A second is whole once a later vector of its modality came; the window is ready when both
    // modalities are past it, or one is and the other is grace_s late.
    const double audio_past = latest_audio_ - static_cast<double>(end),
                 face_past = latest_face_ - static_cast<double>(end);
    const bool ready = at_end ? second_of(rows_.time_s.back()) >= end - 1
                              : (audio_past >= 0 && face_past >= 0) || std::max(audio_past, face_past) >= grace_s_;
    if (!ready) break;
    // The window's rows, and its seconds as a recording's are resampled.
    std::size_t first = 0, last = 0;
    while (first < rows_.rows() && second_of(rows_.time_s[first]) < next_from_) ++first;
    last = first;
    while (last < rows_.rows() && second_of(rows_.time_s[last]) < end) ++last;
    Recording span;
    span.id = recording_;
    span.subject = subject_;
    const auto from = static_cast<Eigen::Index>(first), count = static_cast<Eigen::Index>(last - first);
    span.audio = rows_.audio.middleRows(from, count);
    span.face = rows_.face.middleRows(from, count);
    const auto b = static_cast<std::ptrdiff_t>(first), e = static_cast<std::ptrdiff_t>(last);
    span.time_s.assign(rows_.time_s.begin() + b, rows_.time_s.begin() + e);
    span.has_audio.assign(rows_.has_audio.begin() + b, rows_.has_audio.begin() + e);
    span.has_face.assign(rows_.has_face.begin() + b, rows_.has_face.begin() + e);
    span.label.assign(rows_.label.begin() + b, rows_.label.begin() + e);
    const Seconds seconds = resample(span);
    // The first second with no row at all: the run of covered seconds ends there.
    long long gap = end;
    if (span.rows() == 0) {
      gap = next_from_;
    } else {
      if (seconds.start_s > next_from_) gap = next_from_;
      for (std::size_t k = 0; k < seconds.size() && gap == end; ++k)
        if (!seconds.covered[k]) gap = seconds.start_s + static_cast<long long>(k);
      if (gap == end && seconds.start_s + static_cast<long long>(seconds.size()) < end)
        gap = seconds.start_s + static_cast<long long>(seconds.size());
    }
    if (gap == end) {
      auto windows = make_windows(seconds, options_);
      for (auto& w : windows) out.push_back(std::move(w));
      next_from_ += options_.stride_s();
    } else {
      // As make_windows does after a gap: the next run starts at the next covered second.
      std::size_t next = 0;
      while (next < rows_.rows() && second_of(rows_.time_s[next]) <= gap) ++next;
      if (next == rows_.rows()) {
        // Nothing after the gap yet: the next window starts with the next row that comes.
        drop_before(rows_, next);
        started_ = false;
        break;
      }
      next_from_ = second_of(rows_.time_s[next]);
    }
    std::size_t behind = 0;
    while (behind < rows_.rows() && second_of(rows_.time_s[behind]) < next_from_) ++behind;
    drop_before(rows_, behind);
  }
  return out;
}

}  // namespace vita::rupture
