// Voice activity per frame: a frame is speech when its energy stands far enough above an
// adaptive noise floor and enough of that energy lies in the speech band; speech starts after
// `onset_ms` of speech frames and ends `hangover_ms` after the last one (hang-over), so short
// gaps between words and plosive closures do not split a phrase.
//
// Times are stream times in seconds: samples seen / rate, never the wall clock, so a file fed
// faster than real time gives the same answer as a microphone.
#pragma once

#include <vita_audio/biquad.hpp>

#include <cstdint>
#include <deque>
#include <limits>
#include <utility>
#include <vector>

namespace vita::audio {

struct VadOptions {
  int frame_ms = 20;  // 10..30
  // The speech band, whose share of the energy is checked. Its lower edge sits below the
  // fundamental of low male voices (flite's rms has much of its energy at 100-150 Hz) and above
  // mains hum; the upper edge is lowered to 0.45 x rate for audio at low rates (8 kHz).
  double band_low_hz = 80.0;
  double band_high_hz = 4000.0;
  double min_band_ratio = 0.35;  // speech-band energy / total energy
  double margin_db = 10.0;       // a speech frame is this far above the noise floor
  double min_energy_db = -55.0;  // dBFS; quieter frames are never speech
  int onset_ms = 60;             // speech frames in a row before speech starts
  // While a gate is set (set_gate_db: the robot's echo may be heard), speech frames in a row
  // before speech starts; 0: onset_ms. What an echo canceller leaves of the robot's voice for a
  // moment (a line's first syllable, before its filter has caught up) is a burst shorter than a
  // syllable, where the coachee's voice over the gate lasts a syllable at least.
  int gated_onset_ms = 0;
  int hangover_ms = 300;  // non-speech after the last speech frame before speech ends
  // The noise floor is the quietest frame of the last `floor_window_s` (minimum statistics):
  // speech dips between syllables and words many times a second, so the minimum stays at the
  // noise while someone talks, and a lasting rise in the noise is followed within the window.
  double floor_window_s = 3.0;
};

struct VadFrame {
  double start_s = 0;
  double energy_db = 0;   // frame mean square, dBFS (a full-scale sine is -3 dB)
  double floor_db = 0;    // noise floor after this frame
  double band_ratio = 0;  // speech-band share of the energy
  bool speech_frame = false;
  bool in_speech = false;  // the detector's state after this frame
};

struct VadEvent {
  enum class Type { speech_start, speech_end };
  Type type = Type::speech_start;
  double t_s = 0;         // onset (start) or end of the last speech frame (end)
  double start_s = 0;     // the segment's onset
  double duration_s = 0;  // speech_end: end - onset
};

class VoiceActivityDetector {
 public:
  VoiceActivityDetector(int rate, VadOptions options = {});

  // Feeds mono samples; appends completed frames and the events they caused.
  void process(const float* mono, std::size_t count, std::vector<VadFrame>* frames, std::vector<VadEvent>& events);
  // Ends the stream: an open speech segment ends at its last speech frame.
  void finish(std::vector<VadEvent>& events);

  // An extra floor for the frames processed from now on (dBFS; frames not above it are never
  // speech): the echo gate, raised while the robot's own voice may reach the microphone.
  // -infinity (the default) turns it off.
  void set_gate_db(double gate_db) { gate_db_ = gate_db; }
  double gate_db() const { return gate_db_; }
  // The onset while a gate is set (VadOptions::gated_onset_ms; 0: onset_ms), from now on.
  void set_gated_onset_ms(int ms);
  double floor_db() const { return floor_db_; }

  double now_s() const { return static_cast<double>(samples_seen_) / rate_; }
  // How far the detector's decisions are final: every speech_start or speech_end still to come
  // is dated at or after this (stream seconds). In speech it is the end of the last speech frame
  // (the end the hang-over may yet confirm); outside, the first frame of a run that may yet
  // become an onset, or the end of the last whole frame. Never decreases.
  double settled_s() const;
  bool in_speech() const { return in_speech_; }
  int rate() const { return rate_; }
  const VadOptions& options() const { return opt_; }

 private:
  void end_frame(std::vector<VadFrame>* frames, std::vector<VadEvent>& events);

  int rate_;
  VadOptions opt_;
  std::size_t frame_len_;
  Biquad hp1_, hp2_, lp1_, lp2_;  // 4th-order band pass: two high-pass and two low-pass sections
  double sum_all_ = 0, sum_band_ = 0;
  std::size_t in_frame_ = 0;
  std::int64_t samples_seen_ = 0;
  double floor_db_ = 0;
  double gate_db_ = -std::numeric_limits<double>::infinity();
  std::size_t window_frames_ = 1;
  std::int64_t frame_index_ = 0;
  std::deque<std::pair<std::int64_t, double>> minima_;  // (frame, energy), energies increasing
  bool in_speech_ = false;
  int speech_run_ = 0, silence_run_ = 0;
  int onset_frames_, gated_onset_frames_, hangover_frames_;
  double run_start_s_ = 0, segment_start_s_ = 0, last_speech_end_s_ = 0;
};

// Mono from interleaved: the mean of the channels.
void downmix(const float* interleaved, std::size_t frames, int channels, std::vector<float>& mono);

}  // namespace vita::audio
