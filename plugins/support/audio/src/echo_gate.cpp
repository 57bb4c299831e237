#include <vita_audio/echo_gate.hpp>

#include <algorithm>
#include <cmath>

namespace vita::audio {

namespace {
constexpr double kNone = -std::numeric_limits<double>::infinity();

// A sliding maximum: candidates kept in decreasing order, the oldest dropped past the window.
void push_max(std::deque<std::pair<std::int64_t, double>>& d, std::int64_t t, double v) {
  while (!d.empty() && d.back().second <= v) d.pop_back();
  d.emplace_back(t, v);
}
void expire(std::deque<std::pair<std::int64_t, double>>& d, std::int64_t oldest) {
  while (!d.empty() && d.front().first < oldest) d.pop_front();
}
}  // namespace

void EchoGate::reference(std::int64_t now_ns, const float* mono, std::size_t count) {
  if (count == 0) return;
  has_reference_ = true;
  latest_reference_ns_ = std::max(latest_reference_ns_, now_ns);
  double sum = 0;
  for (std::size_t i = 0; i < count; ++i) sum += static_cast<double>(mono[i]) * mono[i];
  push_max(reference_, now_ns, 10.0 * std::log10(sum / static_cast<double>(count) + 1e-12));
}

void EchoGate::playback_started(std::int64_t) {
  ++playing_;
  playback_events_ = true;
}

void EchoGate::playback_ended(std::int64_t now_ns) {
  playing_ = std::max(0, playing_ - 1);
  ended_ns_ = now_ns;
}

double EchoGate::reference_max_db(std::int64_t now_ns) {
  expire(reference_, now_ns - opt_.window_ns);
  return reference_.empty() ? kNone : reference_.front().second;
}

bool EchoGate::reference_behind(std::int64_t heard_ns) const {
  if (!has_reference_ || heard_ns <= latest_reference_ns_) return false;
  if (playing_ > 0) return true;
  // Without playback events, or after the line's end: only while the last reference may still
  // be followed by more, unless the line was seen to end after it.
  return ended_ns_ < latest_reference_ns_ && heard_ns - latest_reference_ns_ < opt_.window_ns;
}

bool EchoGate::robot_speaking(std::int64_t now_ns) {
  if (playback_events_) return playing_ > 0;
  return has_reference_ && reference_max_db(now_ns) > opt_.reference_quiet_db;
}

double EchoGate::gate_db(std::int64_t now_ns, double floor_db) {
  if (has_reference_) {
    const double reference_db = reference_max_db(now_ns);
    if (reference_db <= opt_.reference_quiet_db) return kNone;
    return reference_db + coupling_db() + opt_.margin_db;
  }
  if (playing_ > 0 || now_ns - ended_ns_ < opt_.tail_ns) return floor_db + opt_.playback_margin_db;
  return kNone;
}

}  // namespace vita::audio
