// utility.speech_stream when its inputs arrive in every order the bus allows. The reply's
// sentences (language/sentences), the tree's line (tree/say) and the moderation answers come
// on different sockets, so the node may see the tree's line before the reply's last sentence,
// or while that sentence is still being checked. The node's handlers are called directly and
// the test answers each moderation call when it chooses, so every order is reproduced exactly,
// not left to the scheduler (in a pipeline they race: tests/audio/test_streamed_reply.cpp).
#include "../plugin/test_helpers.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/vita.hpp>

#include <catch2/catch.hpp>
#include <vita_test/plugin_node.hpp>

#include <deque>

using nlohmann::json;

namespace {

// The kit's context holds every moderation call (a call with a handler) until the test
// answers it.
class HeldCalls : public vita::testing::RecordingContext {
 public:
  // Answers the oldest call still held; returns the text it was about.
  std::string answer(bool flagged) {
    REQUIRE(held_calls() > 0);
    REQUIRE(next_held_call().service == "check");
    const std::string text = vita::msg::Text::from_message(next_held_call().request).text;
    vita::msg::Record verdict;
    verdict.fields = {{"flagged", flagged}, {"categories", json::object()}};
    vita::CallResult r;
    r.reply = verdict.to_message();
    reply_next(std::move(r));
    return text;
  }

  // What went to the TTS on `utterance`, in order, as "text|final".
  std::vector<std::string> pieces() const {
    std::vector<std::string> out;
    for (const auto& [port, m] : published) {
      if (port != "utterance") continue;
      const auto u = vita::msg::Utterance::from_message(m);
      out.push_back(u.text + "|" + (u.meta.value("final", false) ? "final" : "more"));
    }
    return out;
  }

  std::vector<json> spoken() const {
    std::vector<json> out;
    for (const auto& [port, m] : published)
      if (port == "spoken") out.push_back(vita::msg::Event::from_message(m).data);
    return out;
  }

  std::string line_of_first_piece() const {
    for (const auto& [port, m] : published)
      if (port == "utterance") return vita::msg::Utterance::from_message(m).meta.value("line", "");
    return {};
  }
};

const std::string kFirst = "That sounds like a lovely afternoon by the river.";
const std::string kSecond = "What made it feel so special for you?";
const std::string kSafe = "Thank you for sharing that with me.";
constexpr long long kRequest = 7;

struct Stream {
  std::shared_ptr<vita::Node> node;
  HeldCalls ctx;

  Stream() {
    static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
    node = vita::test::configured_node(registry, "utility.speech_stream", json::object());
    node->start(ctx);
  }

  void deliver(const char* port, const vita::Message& m) { node->on_message(ctx, vita::Input{port, m, 0}); }

  // language.openai's sentence `index` of reply kRequest.
  void sentence(long long index, const std::string& text) {
    vita::msg::Utterance u;
    u.text = text;
    u.meta = {{"final", false}, {"index", index}, {"request", kRequest}, {"backend", "openai"}};
    deliver("sentences", u.to_message());
  }

  // The tree's line: the reply itself (its meta names the request), or a line of its own.
  void say_reply(const std::string& text, long long sentences) {
    vita::msg::Utterance u;
    u.text = text;
    u.meta = {{"request", kRequest}, {"sentences", sentences}, {"kind", "follow_up"}};
    deliver("say", u.to_message());
  }
  void say_instead(const std::string& text) {
    vita::msg::Utterance u;
    u.text = text;
    u.meta = {{"kind", "safe"}};
    deliver("say", u.to_message());
  }

  // The speaker's `spoken` for the line the stream has been sending.
  void speaker_done(bool interrupted = false) {
    vita::msg::Event e;
    e.label = "spoken";
    e.data = {{"utterance", ctx.line_of_first_piece()}, {"interrupted", interrupted}, {"seconds", 3.5}};
    deliver("played", e.to_message());
  }
};

}  // namespace

TEST_CASE("speech_stream: a sentence still being checked when the tree replaces the reply is not said after it",
          "[audio][streaming]") {
  Stream s;
  s.sentence(0, kFirst);
  CHECK(s.ctx.answer(false) == kFirst);
  s.sentence(1, kSecond);
  REQUIRE(s.ctx.held_calls() == 1);  // the second sentence is in moderation...
  s.say_instead(kSafe);              // ...when the tree's own line arrives
  s.ctx.answer(false);               // and then the check passes
  // The replacement ended the line: nothing reaches the TTS after its final piece.
  CHECK(s.ctx.pieces() == std::vector<std::string>{kFirst + "|more", kSafe + "|final"});
  s.speaker_done();
  const auto spoken = s.ctx.spoken();
  REQUIRE(spoken.size() == 1);
  CHECK(spoken[0]["replaced"] == true);
  CHECK(spoken[0]["text"] == kSafe);
}

TEST_CASE("speech_stream: a sentence of a replaced reply that comes after the tree's line is dropped",
          "[audio][streaming]") {
  Stream s;
  s.sentence(0, kFirst);
  s.ctx.answer(false);
  s.say_instead(kSafe);
  s.sentence(1, kSecond);          // the reply's last sentence, overtaken by the tree's line
  CHECK(s.ctx.held_calls() == 0);  // not even checked: it will not be said
  CHECK(s.ctx.pieces() == std::vector<std::string>{kFirst + "|more", kSafe + "|final"});
  s.speaker_done();
  const auto spoken = s.ctx.spoken();
  REQUIRE(spoken.size() == 1);
  CHECK(spoken[0]["replaced"] == true);
}

TEST_CASE("speech_stream: the tree's line may come before the reply's last sentence", "[audio][streaming]") {
  Stream s;
  s.sentence(0, kFirst);
  s.ctx.answer(false);
  s.say_reply(kFirst + " " + kSecond, 2);                               // the tree has the whole reply...
  CHECK(s.ctx.pieces() == std::vector<std::string>{kFirst + "|more"});  // ...but one sentence is still due
  s.sentence(1, kSecond);
  CHECK(s.ctx.answer(false) == kSecond);
  // The second sentence belongs to the same line, which the end mark then closes.
  CHECK(s.ctx.pieces() == std::vector<std::string>{kFirst + "|more", kSecond + "|more", "|final"});
  s.speaker_done();
  const auto spoken = s.ctx.spoken();
  REQUIRE(spoken.size() == 1);
  CHECK(spoken[0]["text"] == kFirst + " " + kSecond);
  CHECK(spoken[0]["sentences"] == 2);
  CHECK(spoken[0]["replaced"] == false);
}

TEST_CASE("speech_stream: the next reply's sentences start a new line", "[audio][streaming]") {
  Stream s;
  s.sentence(0, kFirst);
  s.ctx.answer(false);
  s.say_reply(kFirst, 1);
  s.speaker_done();
  REQUIRE(s.ctx.spoken().size() == 1);
  // Request kRequest + 1: a new reply, a new line.
  vita::msg::Utterance u;
  u.text = kSecond;
  u.meta = {{"final", false}, {"index", 0}, {"request", kRequest + 1}};
  s.deliver("sentences", u.to_message());
  CHECK(s.ctx.answer(false) == kSecond);
  std::vector<std::string> lines;
  for (const auto& [port, m] : s.ctx.published)
    if (port == "utterance") lines.push_back(vita::msg::Utterance::from_message(m).meta.value("line", ""));
  REQUIRE(lines.size() == 3);
  CHECK(lines[0] == lines[1]);
  CHECK(lines[2] != lines[0]);
}
