// utility.speech_stream: the robot starts saying a generated reply at its first sentence.
//
// A streaming language back-end (language.openai) publishes each sentence of its reply on
// `sentences` while the rest is still being generated; the behaviour tree gets the whole line
// only at the end, moderates it and publishes it on tree/say. This node stands between both
// and the TTS: each sentence is checked with the moderation service, in order, and goes to the
// TTS as soon as it passes, as one piece of a line (meta.line, meta.final = false), so the TTS
// and the speaker make one utterance of the whole reply. When the tree's line arrives it closes
// the utterance; when the tree replaced the reply (its whole-line check flagged it) the
// replacement is said instead of what had not been said yet. Lines that were not streamed
// (greetings, scripted lines of a back-end that does not stream) are said whole.
//
// The tree waits for `spoken` from this node, once per line it said, after the speaker has
// finished (or was stopped by a barge-in: `interrupted: true`), with the line as the tree
// said it, so the session records the whole line and whether it was cut short.
#include <vita/vita.hpp>

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <deque>
#include <optional>

namespace {

using nlohmann::json;

// Any number counts: a counter may come back from the wire, or from the tree's blackboard, as
// a floating-point value.
long long meta_int(const json& meta, const char* key, long long otherwise) {
  if (!meta.is_object()) return otherwise;
  auto it = meta.find(key);
  if (it == meta.end() || !it->is_number()) return otherwise;
  return it->is_number_float() ? std::llround(it->get<double>()) : it->get<long long>();
}

class SpeechStream final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("utility.speech_stream", vita::Kind::utility,
                     "Speaks a streamed reply sentence by sentence, each moderated first; one `spoken` per line");
    c.input("say", "utterance", "The tree's lines (tree/say): closes a streamed reply, or is said whole");
    c.optional_input("sentences", "utterance",
                     "Sentences of the reply being generated (language.openai's `sentences`, meta.request and index)");
    c.input("played", "event", "The speaker's `spoken` events (data.utterance names the line; interrupted)");
    c.output("utterance", "utterance", "Pieces of lines for the TTS: meta.line (the utterance id) and meta.final");
    c.output("spoken", "event",
             "spoken, once per tree line, when the speaker has finished it: data {text, kind, utterance, "
             "interrupted, seconds, streamed, sentences, flagged_sentence, replaced}");
    c.output("events", "event",
             "sentence {line, index, text, check_ms} as each goes to the TTS; sentence_flagged {line, index, text, "
             "categories, error}");
    c.call("check", "text", "record", "Moderation of each sentence (moderation.*'s check)", false);
    c.param("moderate", vita::ParamType::boolean, "Check each streamed sentence before it is spoken").def(true);
    c.param("replacement", vita::ParamType::string,
            "Said instead of a flagged sentence and the rest of its reply (when the tree keeps the line)")
        .def("Let's take a moment and continue with the exercise.");
    c.param("check_deadline_ms", vita::ParamType::integer, "Deadline of each moderation call; a late answer is a flag")
        .def(2000)
        .range(10, 60000);
    return c;
  }

  void configure(const vita::Params& p) override {
    moderate_ = p.get<bool>("moderate");
    replacement_ = p.get<std::string>("replacement");
    deadline_ = std::chrono::milliseconds(p.get<long long>("check_deadline_ms"));
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "sentences") {
      sentence(ctx, vita::msg::Utterance::from_message(in.message));
    } else if (in.port == "say") {
      say(ctx, vita::msg::Utterance::from_message(in.message));
    } else {
      played(ctx, vita::msg::Event::from_message(in.message));
    }
  }

 private:
  struct Line {
    std::string id;
    long long request = -1;  // the back-end's request counter; -1: a line said whole
    bool streamed = false;
    std::deque<vita::msg::Utterance> to_check;  // sentences waiting for moderation, in order
    bool checking = false;
    long long received = 0, handled = 0, sent = 0, expected = -1;
    long long flagged_at = -1;
    bool have_say = false, same_reply = false, replaced = false, closed = false;
    bool speaker_done = false;
    vita::msg::Utterance say;
    json speaker;  // the speaker's spoken data
  };

  Line& start_line(bool streamed, long long request) {
    current_.emplace();
    current_->id = "line-" + std::to_string(++lines_);
    current_->streamed = streamed;
    current_->request = request;
    return *current_;
  }

  void sentence(vita::Context& ctx, const vita::msg::Utterance& u) {
    const long long request = meta_int(u.meta, "request", -1);
    // The reply's sentences and the tree's line come on different sockets, in either order:
    // a sentence of the line being said belongs to it even after the tree's line came.
    if (!current_ || !current_->streamed || current_->request != request) {
      if (current_ && !current_->speaker_done)
        ctx.log().warn("{}: abandoned for a new reply before its line arrived", current_->id);
      start_line(true, request);
    } else if (current_->closed || current_->speaker_done) {
      // The tree replaced the reply, or the line was stopped: the rest of it is not said.
      ctx.log().debug("{}: sentence {} of a line that has ended is not said", current_->id,
                      meta_int(u.meta, "index", -1));
      return;
    }
    ++current_->received;
    current_->to_check.push_back(u);
    advance(ctx);
  }

  void say(vita::Context& ctx, const vita::msg::Utterance& u) {
    if (!current_ || !current_->streamed || current_->have_say) {
      // Not streamed: said whole, at once (the tree chose or checked it itself).
      Line& line = start_line(false, -1);
      line.have_say = true;
      line.say = u;
      send(ctx, line, u.text, u, true);
      line.closed = true;
      return;
    }
    Line& line = *current_;
    line.have_say = true;
    line.say = u;
    line.same_reply = meta_int(u.meta, "request", -2) == line.request;
    if (line.same_reply) {
      line.expected = meta_int(u.meta, "sentences", line.received);
    } else {
      // The tree said something else (its whole-line check flagged the reply): that line
      // replaces whatever of the reply had not been said yet.
      line.replaced = true;
      line.to_check.clear();
      if (!line.speaker_done) send(ctx, line, u.text, u, true);
      line.closed = true;
      ctx.log().info("{}: the tree replaced the streamed reply", line.id);
    }
    advance(ctx);
    maybe_spoken(ctx);
  }

  void played(vita::Context& ctx, const vita::msg::Event& e) {
    if (!current_ || e.label != "spoken" || e.data.value("utterance", std::string()) != current_->id) return;
    current_->speaker_done = true;
    current_->speaker = e.data;
    current_->to_check.clear();  // a stopped line says nothing more
    maybe_spoken(ctx);
  }

  // Moves the line on: the next sentence to check, or the end of the utterance once the tree's
  // line has come and every sentence of the reply has been handled.
  void advance(vita::Context& ctx) {
    if (!current_) return;
    Line& line = *current_;
    if (line.closed || line.speaker_done) return;
    if (line.flagged_at >= 0) line.to_check.clear();
    if (!line.checking && !line.to_check.empty()) {
      check(ctx, line);
      return;
    }
    if (line.checking || !line.have_say || !line.same_reply) return;
    if (line.flagged_at < 0 && line.handled < line.expected) return;  // sentences still on their way
    const bool flagged = line.flagged_at >= 0;
    send(ctx, line, flagged ? replacement_ : std::string(), line.say, true);
    line.closed = true;
  }

  void check(vita::Context& ctx, Line& line) {
    vita::msg::Utterance u = line.to_check.front();
    line.to_check.pop_front();
    if (!moderate_) {
      ++line.handled;
      forward(ctx, line, u, 0.0);
      advance(ctx);
      return;
    }
    line.checking = true;
    vita::msg::Text text;
    text.text = u.text;
    const auto t0 = std::chrono::steady_clock::now();
    const std::string id = line.id;
    ctx.call("check", text.to_message(), deadline_, [this, &ctx, u, t0, id](vita::CallResult r) {
      if (!current_ || current_->id != id) return;  // the line was abandoned meanwhile
      Line& l = *current_;
      l.checking = false;
      ++l.handled;
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      json verdict = r.ok() ? vita::msg::Record::from_message(r.reply).fields : json::object();
      const bool flagged = !r.ok() || verdict.value("flagged", true);
      if (l.speaker_done || l.closed) {
        // Stopped meanwhile, or the tree's own line replaced the reply and ended the
        // utterance while this sentence was being checked: nothing more is said.
      } else if (flagged) {
        l.flagged_at = meta_int(u.meta, "index", l.handled - 1);
        vita::msg::Event e;
        e.label = "sentence_flagged";
        e.data = {{"line", l.id},
                  {"index", l.flagged_at},
                  {"text", u.text},
                  {"categories", verdict.value("categories", json::object())},
                  {"error", r.ok() ? verdict.value("error", json()) : json(r.error)}};
        ctx.publish("events", e.to_message());
        ctx.log().warn("{}: sentence {} not said (flagged{}{})", l.id, l.flagged_at, r.ok() ? "" : ": ",
                       r.ok() ? "" : r.error);
      } else {
        forward(ctx, l, u, ms);
      }
      advance(ctx);
    });
  }

  void forward(vita::Context& ctx, Line& line, const vita::msg::Utterance& u, double check_ms) {
    send(ctx, line, u.text, u, false);
    vita::msg::Event e;
    e.label = "sentence";
    e.data = {{"line", line.id},
              {"index", meta_int(u.meta, "index", line.sent - 1)},
              {"request", line.request},
              {"text", u.text},
              {"check_ms", check_ms}};
    ctx.publish("events", e.to_message());
  }

  void send(vita::Context& ctx, Line& line, const std::string& text, const vita::msg::Utterance& like, bool final) {
    vita::msg::Utterance out;
    out.text = text;
    out.emotion = like.emotion;
    out.gesture = like.gesture;
    out.meta = like.meta.is_object() ? like.meta : json::object();
    out.meta["line"] = line.id;
    out.meta["final"] = final;
    ++line.sent;
    ctx.publish("utterance", out.to_message());
  }

  void maybe_spoken(vita::Context& ctx) {
    if (!current_ || !current_->speaker_done || !current_->have_say) return;
    const Line& line = *current_;
    vita::msg::Event e;
    e.label = "spoken";
    e.data = {{"text", line.say.text},
              {"kind", line.say.meta.value("kind", json())},
              {"utterance", line.id},
              {"interrupted", line.speaker.value("interrupted", false)},
              {"seconds", line.speaker.value("seconds", 0.0)},
              {"file", line.speaker.value("file", std::string())},
              {"streamed", line.streamed},
              {"sentences", line.streamed ? line.received : 0},
              {"flagged_sentence", line.flagged_at >= 0 ? json(line.flagged_at) : json()},
              {"replaced", line.replaced}};
    if (line.speaker.contains("barge_in")) e.data["barge_in"] = line.speaker["barge_in"];
    ctx.publish("spoken", e.to_message());
    current_.reset();
  }

  bool moderate_ = true;
  std::string replacement_;
  std::chrono::milliseconds deadline_{2000};
  std::optional<Line> current_;
  long long lines_ = 0;
};

}  // namespace

VITA_PLUGIN(SpeechStream)
