// An acoustic echo canceller: removes the robot's own voice, as its loudspeaker and the room
// carry it back, from the microphone's signal, given the signal the loudspeaker played (the
// reference), aligned so that reference sample n was played no later than its echo reaches
// microphone sample n.
//
// The echo path (loudspeaker, air, room, microphone) is modelled as a linear filter as long as
// the room's reverberant tail (`filter_ms`), learnt while the robot speaks by a partitioned-block
// frequency-domain adaptive filter (overlap-save, constrained gradient), adapted as a Kalman
// filter per partition and frequency bin: a bin learns as fast as the filter's uncertainty
// there allows and all but stops where the error is not echo. A block of B samples costs a few
// FFTs of 2B points and a few multiply-adds per bin and partition, where the same filter in the
// time domain would cost its length per sample.
//
// The robot's lines are lined up with the microphone by their stamps, each line anew, so a
// line's echo can come a sample or a few later or earlier than the line before's. A filter
// learnt at the old delay leaves most of the echo above 1 kHz until it has learnt it again, so
// the echo path's delay is followed (`follow_delay_ms` each way): when the echo estimate, moved
// by some lag, would explain the microphone far better, the filter is moved by that lag.
//
// Double talk (the coachee speaking over the robot) must not teach the filter the coachee's
// voice. Two filters run: a background one that always adapts, and the foreground one whose
// echo estimate is subtracted. The background's filter is copied into the foreground only when
// its residual has been smaller for a while by more than chance allows (measured against how
// much the two filters' outputs differ); when the background has diverged (its residual much
// larger) it is put back to the foreground's. So near speech, which makes the adapting filter
// wander, never reaches the output's filter, and the canceller never needs a separate
// double-talk verdict to stop learning.
//
// What the filter leaves (the room's tail past the filter, misadjustment, a sound in a band it
// has not learnt yet, an echo path that has just changed) is suppressed bin by bin, on a
// short-time spectrum of the residual (square-root Hann frames of two blocks, one block apart:
// the output comes one block late). In each bin the echo left is the larger of the filter's echo
// estimate there over the measured echo return loss enhancement (ERLE) and the share of the
// residual coherent with both the microphone and the reference at the echo path's main delay
// (what the microphone heard of the robot and the filter did not remove). The coachee's voice
// is not coherent with the reference, so a coachee speaking over the robot keeps the bands where
// their voice stands above the robot's residual. A bin whose residual is not well above
// `overestimate` times that estimate is attenuated (at most `suppress_db`, never under the
// room's noise in that bin, so a voice detector behind does not learn a floor quieter than the
// room). Before the filter has proved itself (ERLE of `converged_erle_db`, or `startup_s` of
// robot speech), the echo is also assumed to be as loud as
// `coupling_db` above the reference: the first words of the first line must not open a turn.
//
// What it cannot cancel: anything not linear in the reference (a loudspeaker driven into
// distortion, rattling, clipping), an echo path that keeps changing faster than the filter
// learns (someone walking between loudspeaker and microphone: the filter follows within a few
// hundred ms), echo later than `filter_ms` after the reference, and a reference that does not
// match what was played (a sound server's volume or effects after VITA's `played`).
#pragma once

#include <complex>
#include <cstddef>
#include <memory>
#include <vector>

namespace vita::audio {

struct EchoCancellerOptions {
  double filter_ms = 600;           // the echo path's length the filter covers (delay plus room tail)
  double step = 1.0;                // scale of the adapting filter's Kalman gains, 0..1
  double follow_delay_ms = 2;       // how far (each way) the echo path's delay is followed; 0: not
  bool suppress = true;             // the residual echo suppressor
  double tail_ms = 200;             // the suppressor watches this long past the filter's span (the room's tail)
  double suppress_db = 40;          // the most the suppressor attenuates a block
  double overestimate = 6.0;        // residual echo estimate's safety factor in the suppressor
  double coupling_db = 10;          // until converged: the loudest the echo can be, relative to the reference
  double converged_erle_db = 10;    // the ERLE after which the filter's own estimates are trusted
  double startup_s = 3;             // or after this much robot speech
  double reference_quiet_db = -70;  // reference blocks quieter than this (dBFS) teach nothing
};

// Per-block figures, for the node's log and for tests.
struct EchoCancellerState {
  double erle_db = 0;          // echo return loss enhancement of the filter alone, as measured lately
  double echo_gain_db = -100;  // the echo path's gain as learnt: the echo estimate over the loudest reference
  double gain_db = 0;          // the suppressor's gain on the last block
  bool converged = false;      // the filter's estimate is trusted (or startup_s has passed)
  bool reference_active = false;
  long long foreground_updates = 0, background_resets = 0;
  long long delay_shifts = 0;  // how often the filter was moved to follow the echo path's delay
  long long path_changes = 0;  // how often a changed echo path was taken from the shadow filter
};

class EchoCanceller {
 public:
  // `block` samples per call (the FFT is 2 * block points; any size kissfft factors well:
  // products of 2, 3 and 5).
  EchoCanceller(int rate, std::size_t block, EchoCancellerOptions options = {});
  ~EchoCanceller();
  EchoCanceller(EchoCanceller&&) noexcept;
  EchoCanceller& operator=(EchoCanceller&&) noexcept;

  // One block: `mic` and the aligned `reference` in, the microphone without the echo out (`out`
  // may be `mic`).
  void process(const float* mic, const float* reference, float* out);

  std::size_t block() const;
  int rate() const;
  std::size_t partitions() const;
  const EchoCancellerState& state() const;
  // How loud the echo left in the output is, relative to the reference (dB): the coupling a
  // level gate behind the canceller allows for (detector.vad's `reference`, which adds its own
  // margin). Until the filter has converged, coupling_db; then the learnt echo path gain less
  // the measured ERLE (and never more than coupling_db).
  double echo_left_db() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The largest block of at most `most` samples that divides `chunk` and factors into 2, 3 and 5
// (a fast FFT); 0 when none of at least `least` does.
std::size_t echo_block_for(std::size_t chunk, std::size_t most, std::size_t least);

}  // namespace vita::audio
