// What the speech synthesis plugins (actuator.tts_flite, actuator.tts_openai) share on their
// output side: which utterance a line belongs to, and how a synthesiser's samples become the
// pipeline's audio chunks.
#pragma once

#include <vita/messages.hpp>
#include <vita/node.hpp>
#include <vita_audio/resampler.hpp>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace vita::audio {

// A line as the tree or utility.speech_stream sends it. A streamed reply comes in pieces that
// name their line in meta.line and say with meta.final whether more follows; they are one
// utterance, whose sentences are numbered and timed across the pieces.
class LineJoiner {
 public:
  explicit LineJoiner(std::string id_prefix) : prefix_(std::move(id_prefix)) {}

  struct Line {
    std::string utterance;  // the id the audio is marked with
    int sentences = 0;      // sentences said so far
    double offset_s = 0;    // their duration
    std::string text;       // the line's text so far (the pieces of a streamed line joined)
    std::string kind;       // its meta.kind (greeting, follow_up, ...), "" when not given
    // What the line's end mark says it was: {text, kind}.
    nlohmann::json said() const { return {{"text", text}, {"kind", kind}}; }
  };
  // The line this piece belongs to: a new one unless it continues the open streamed line.
  // `line` is "" for a line of its own; `final` false keeps the line open for more pieces.
  Line& piece(const std::string& line, bool final);
  // The same for a piece to say, whose text joins the line's and whose kind becomes its kind.
  Line& add(const struct LineToSay& say);
  // Reads meta.line and meta.final of an utterance (absent: "" and true).
  static std::pair<std::string, bool> line_of(const msg::Utterance& u);

 private:
  std::string prefix_;
  std::string open_line_;  // the streamed line still open, "" when none
  Line current_;
  int count_ = 0;
};

// What a TTS node's `utterance` input (the tree's lines, streamed pieces) or `text` input
// (final transcripts, e.g. a simulated coachee's answers) asks it to say; nothing for a
// partial transcript.
struct LineToSay {
  std::string text;
  std::string line;  // meta.line of a streamed piece, "" for a line of its own
  bool final = true;
  std::string kind;  // meta.kind of an utterance, "" when not given
};
std::optional<LineToSay> line_to_say(const Input& in);

// Cuts a synthesiser's samples into chunks of chunk_ms at the output rate, resampling when
// the voice's own rate differs, and marks the chunk that ends a line. One sentence at a time:
// begin(), add() as the samples come, finish().
class ChunkedAudioOut {
 public:
  using Publish = std::function<void(std::vector<float> interleaved, int rate, int channels, bool end_of_line)>;

  // out_rate 0: the voice's own rate.
  ChunkedAudioOut(int out_rate, int chunk_ms) : out_rate_setting_(out_rate), chunk_ms_(chunk_ms) {}

  void begin(int native_rate, int channels);
  bool begun() const { return begun_; }
  void add(const float* interleaved, std::size_t count, const Publish& publish);
  // Publishes what is left; `end_of_line` marks the last chunk (an empty one when nothing is
  // left). Returns the sentence's duration in seconds at the output rate.
  double finish(bool end_of_line, const Publish& publish);
  // A line with no audio at all (empty text, or a failed synthesis) still gets its end.
  void end_without_audio(const Publish& publish, int fallback_rate);

  int rate() const { return out_rate_; }
  int channels() const { return channels_; }

  // Publishes each chunk as an AudioChunk on `port`, marked with the utterance id (and the
  // line's end, with `said`, the line's {text, kind}, when given).
  static Publish to_port(Context& ctx, std::string utterance, nlohmann::json said = {}, std::string port = "audio");

 private:
  void publish_ready(bool at_end, bool end_of_line, const Publish& publish);

  int out_rate_setting_ = 0, chunk_ms_ = 50;
  int out_rate_ = 0, channels_ = 1, last_rate_ = 0;
  bool begun_ = false;
  std::optional<Resampler> resampler_;
  std::vector<float> pending_;  // interleaved, at the output rate, not yet published
  std::size_t frames_out_ = 0;
};

}  // namespace vita::audio
