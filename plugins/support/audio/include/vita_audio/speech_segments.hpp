// What a recogniser that decodes detector.vad's segments needs, whatever the recogniser: the
// coachee's audio as 16-bit mono at the recogniser's rate, kept for a while with its position
// in the stream (SpeechAudio), and the segments the VAD's events name, in order (SegmentQueue).
//
// Everything is in stream time (samples seen / rate, the VAD's clock): audio and events come
// on two ports with no order between them, and a file may come much faster than real time, so
// a segment's audio is found by its position in the stream, never by when it arrived.
#pragma once

#include <vita_audio/resampler.hpp>

#include <vita/contract.hpp>
#include <vita/node.hpp>

#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

namespace vita::audio {

class SpeechAudio {
 public:
  SpeechAudio(int rate, double keep_s) : rate_(rate), keep_(static_cast<std::int64_t>(keep_s * rate)) {}

  // Interleaved float audio at any rate: averaged to mono, resampled, kept as 16-bit.
  // Throws std::runtime_error when the rate changes mid-stream.
  void add(const float* interleaved, std::size_t frames, int channels, int rate);
  // The stream ended: the resampler's tail is added.
  void flush();

  int rate() const { return rate_; }
  std::int64_t begin() const { return start_; }  // first sample still kept
  std::int64_t end() const { return start_ + static_cast<std::int64_t>(pcm_.size()); }
  double end_s() const { return static_cast<double>(end()) / rate_; }
  std::int64_t sample_at(double t_s) const;
  // Copies samples [from, to) (within begin()..end()) into `out`.
  void copy(std::int64_t from, std::int64_t to, std::vector<std::int16_t>& out) const;
  // Drops what lies before `needed_from` and more than keep_s before the end.
  void trim(std::int64_t needed_from);

 private:
  int rate_;
  std::int64_t keep_;
  std::optional<Resampler> resampler_;
  std::vector<float> mono_, resampled_;
  std::deque<std::int16_t> pcm_;
  std::int64_t start_ = 0;
  void append(const std::vector<float>& samples);
};

// A VAD segment in stream seconds; `end_s` is unset while the coachee is still speaking.
struct SpeechSegment {
  double start_s = 0;
  std::optional<double> end_s;
  bool cut_by_stream_end = false;  // end_s is where the audio ended, not the VAD's end of speech
};

// The segments detector.vad's events name, and how far its decisions are settled.
//
// The VAD's `settled {t_s}` marks come in-band on the same port as its speech events, so a mark
// arrives after every event dated before it: once a mark has come, an open segment cannot end
// before its t_s. A recogniser that decodes an open segment only up to settled_s() (plus its
// post-roll) never decodes past the segment's end, however far ahead of the VAD its audio is,
// and its segmentation is a function of the audio alone, not of which port's messages came first.
class SegmentQueue {
 public:
  // detector.vad's speech_start {t_s}, speech_end {t_s, start_s} and settled {t_s, end}; other
  // labels are ignored. `final_mark` (a settled mark's `end`): the VAD has seen the end of the
  // stream and sent every event it will. `audio_end_s` is the end of the audio received so far (used after
  // the stream's end).
  void on_vad_event(const std::string& label, double t_s, double start_s, double audio_end_s, bool final_mark = false);
  // No more audio: every open segment ends at `audio_end_s`.
  void end_of_stream(double audio_end_s);

  // Every speech event still to come is dated at or after this (-1 before the first mark).
  double settled_s() const { return settled_s_; }
  // The VAD sends settled marks: the end of the audio alone does not end its open segment, its
  // final mark does.
  bool vad_settles() const { return settled_s_ >= 0; }
  bool vad_ended() const { return vad_ended_; }

  bool empty() const { return pending_.empty(); }
  std::size_t size() const { return pending_.size(); }
  SpeechSegment& front() { return pending_.front(); }
  // The front segment has been transcribed up to `end_s`.
  void pop(double end_s);
  bool stream_ended() const { return stream_ended_; }

 private:
  std::deque<SpeechSegment> pending_;
  bool stream_ended_ = false, vad_ended_ = false;
  double decoded_until_s_ = -1, settled_s_ = -1;
};

// What every recogniser of VAD segments declares: the inputs `audio` and `vad`, and the
// parameters pre_roll_ms, post_roll_ms, max_segment_s and buffer_s. `verb` says what is done
// with a segment's audio ("decoded", "sent").
void declare_segment_contract(vita::Contract& c, const std::string& verb);
struct SegmentSettings {
  double pre_roll_s = 0.2, post_roll_s = 0.15, max_segment_s = 30, buffer_s = 30;
};
SegmentSettings read_segment_settings(const vita::Params& p);

// A recogniser's two inputs, as both recognisers take them: the audio into SpeechAudio, the
// VAD's events into SegmentQueue, and the end of the stream. The VAD may be far behind the
// audio, so an open segment ends at the VAD's final mark after the audio's end mark (or when
// the pipeline stops: end_of_stream()), not where the audio port's stream ended.
struct RecogniserInput {
  SpeechAudio audio{16000, 30.0};
  SegmentQueue segments;

  // An `audio` chunk or a `vad` event. Throws std::runtime_error naming the sender for audio
  // the buffer cannot take (rate or channels changed).
  void take(const Input& in);
  // No more audio will come (the audio's end mark with the VAD's final mark, or the stop).
  void end_of_stream();
  bool audio_ended() const { return audio_ended_; }

 private:
  bool audio_ended_ = false, flushed_ = false;
};

}  // namespace vita::audio
