// The echo gate: keeps the robot's own voice, coming back from its speaker into the
// microphone, from being taken for the coachee (and so from triggering barge-in or opening a
// turn). While the robot may be heard, a microphone frame can be speech only when it is louder
// than the echo can be.
//
// With the played signal as a reference (actuator.speaker's `played`), the gate is the
// loudest reference frame of the last `window` (which covers the delay from the speaker's
// output to the microphone's input) plus the echo path's coupling (how loud the echo is at the
// microphone relative to the played signal: a property of the robot and the room, measured
// once, see detector.vad's README) plus a margin. The coupling is configured, not learnt from
// the microphone: a learnt one was tried and rejected, because the coachee's first syllables,
// still under the gate, look exactly like a louder echo and raised the gate against the rest
// of their words.
//
// An echo canceller in front knows how loud the echo it left in each chunk is, and says so with
// the chunk (`coupling`, set before the chunk is gated). That coupling is a property of the
// canceller as it cleaned the chunk, not of the sound played: the chunk is gated by the loudest
// played in the window plus it. (Each played chunk once carried the canceller's word from when
// it was played, and the window then kept a line's first words, which cancel poorly, as the gate
// for 480 ms after the filter had caught up: a coachee cutting in just then was heard late.)
//
// Without a reference, the gate follows the speaker's playback events: from playback_start to
// `tail` after playback_end, speech must stand `playback_margin_db` further above the noise
// floor than usual.
//
// Times are steady-clock nanoseconds: the reference and the microphone meet in wall time,
// whatever the audio's own stream time. They are the moments the audio was played and heard
// (the stamps of the messages), not the moments they reach the detector, which may take the
// reference's many small chunks later than the microphone's: audio heard after the last
// reference that has come waits for it (`reference_behind`).
#pragma once

#include <cstdint>
#include <deque>
#include <limits>
#include <optional>
#include <utility>

namespace vita::audio {

struct EchoGateOptions {
  double coupling_db = -10.0;  // the loudest the echo is at the microphone, relative to the played signal
  double margin_db = 6.0;      // how far above the echo speech must be
  std::int64_t window_ns = 300'000'000;
  double playback_margin_db = 20.0;  // without a reference: extra margin above the noise floor
  std::int64_t tail_ns = 300'000'000;
  // Reference frames quieter than this are silence (the robot's pauses) and set no gate.
  double reference_quiet_db = -60.0;
};

class EchoGate {
 public:
  explicit EchoGate(EchoGateOptions options = {}) : opt_(options) {}

  // The robot's played audio (mono), as it is played.
  void reference(std::int64_t now_ns, const float* mono, std::size_t count);
  // From now on, the echo at the microphone is at most coupling_db relative to the played
  // signal (an echo canceller's echo left in the chunk about to be gated), in place of the
  // configured coupling.
  void coupling(double coupling_db) { coupling_db_ = coupling_db; }
  void playback_started(std::int64_t now_ns);
  void playback_ended(std::int64_t now_ns);

  // The gate for microphone frames arriving now, given the detector's noise floor; -infinity
  // when the robot cannot be heard.
  double gate_db(std::int64_t now_ns, double floor_db);

  // The robot is saying a line now, so speech that starts is a barge-in: between its
  // playback_start and playback_end when playback events come, else while its reference was
  // loud within the window. Not in the echo tail after a line's end: a coachee who answers
  // 200 ms after the robot has finished interrupts nothing (the level gate still keeps the
  // tail's echo out).
  bool robot_speaking(std::int64_t now_ns);
  bool has_reference() const { return has_reference_; }
  // Audio heard at `heard_ns` may be the echo of reference that has not come yet: the robot is
  // speaking (its line has not been seen to end after the last reference), or was within the
  // window, and the last reference is older than the audio.
  bool reference_behind(std::int64_t heard_ns) const;
  // The coupling the gate uses now: the latest said, else the configured one.
  double coupling_db() const { return coupling_db_ ? *coupling_db_ : opt_.coupling_db; }

 private:
  double reference_max_db(std::int64_t now_ns);

  EchoGateOptions opt_;
  bool has_reference_ = false;
  std::int64_t latest_reference_ns_ = std::numeric_limits<std::int64_t>::min() / 2;
  int playing_ = 0;
  bool playback_events_ = false;  // a playback_start has come: playing_ says when the robot speaks
  std::int64_t ended_ns_ = std::numeric_limits<std::int64_t>::min() / 2;
  std::deque<std::pair<std::int64_t, double>> reference_;  // (time, level), levels decreasing
  std::optional<double> coupling_db_;                      // an echo canceller's, once it has said one
};

}  // namespace vita::audio
