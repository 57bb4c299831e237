// End of turn from voice activity: the coachee's turn ends when they have been silent for
// `silence_s` after speaking. When a transcript of the turn has arrived and it stops in
// mid-sentence ("... and", "... because", a trailing comma), the turn waits for the longer
// `mid_sentence_silence_s` instead: a pause there is someone thinking, not someone done.
//
// Stream times (seconds of audio) throughout, as in VoiceActivityDetector.
#pragma once

#include <optional>
#include <string>

namespace vita::audio {

struct TurnOptions {
  double silence_s = 1.0;
  double mid_sentence_silence_s = 2.0;
  double min_speech_s = 0.25;  // a turn with less speech (a cough, a click) is dropped
  // A recogniser transcribes every speech segment: the turn does not end before the final
  // transcript of its last segment has arrived, so that the mid-sentence rule sees its words.
  bool await_transcript = false;
};

struct Turn {
  std::string text;       // final transcripts received during the turn, joined by spaces
  double speech_s = 0;    // sum of the speech segments (pauses inside the turn excluded)
  double silence_s = 0;   // from the reference point (robot done, or the previous turn) to the onset
  double start_s = 0;     // first onset
  double end_s = 0;       // end of the last speech segment
  double ended_at_s = 0;  // when the end was decided (end_s + the silence waited, or end of stream)
  int segments = 0;
  bool mid_sentence = false;  // the longer threshold was applied
  bool at_end_of_stream = false;
};

// True when `text` ends in a way that says more is coming: a comma, colon, semicolon or
// dash, or a last word that cannot end an English sentence (and, because, the, to, ...).
bool ends_mid_sentence(const std::string& text);

class TurnTracker {
 public:
  explicit TurnTracker(TurnOptions options = {}) : opt_(options) {}

  void speech_start(double t_s);
  void speech_end(double t_s, double duration_s);
  // A final transcript; `end_s` is the end of the speech it covers (stream seconds), or
  // negative when unknown (a script, a keyboard). One whose speech ended before the open turn
  // began belongs to a turn already ended and is dropped.
  void transcript(const std::string& text, double end_s = -1);
  // A recogniser's partial transcript of the speech still being decoded: the mid-sentence rule
  // reads it until the final arrives.
  void partial(const std::string& text);
  // The silence has lasted long enough but the last segment's final transcript is still out.
  bool waiting_for_transcript(double now_s) const;
  // The last segment's final transcript is still out, however long the silence.
  bool transcript_pending() const;
  // The transcript is not coming (the recogniser is stuck or slow): decide without it.
  void stop_waiting() { transcribed_until_s_ = last_end_s_; }
  // The robot finished speaking at stream time t_s: the silence before the answer counts from here.
  void robot_done(double t_s);
  // Called as audio time passes; returns the turn when its silence has lasted long enough.
  std::optional<Turn> advance(double now_s);
  // The stream ended: an open turn ends now, whatever its silence.
  std::optional<Turn> finish(double now_s);

  bool turn_open() const { return open_; }
  const TurnOptions& options() const { return opt_; }

 private:
  std::optional<Turn> close(double now_s, bool at_end);

  TurnOptions opt_;
  bool open_ = false, speaking_ = false;
  double reference_s_ = 0;
  double onset_s_ = 0, speech_start_s_ = 0, last_end_s_ = 0, speech_sum_s_ = 0;
  int segments_ = 0;
  std::string text_, partial_;
  double transcribed_until_s_ = -1;  // end of the speech the last final transcript covered
};

}  // namespace vita::audio
