// A reply spoken sentence by sentence while the language model is still writing it: a local
// server speaking the OpenAI protocol (server-sent events) streams the reply token by token;
// language.openai publishes each complete sentence, utility.speech_stream has it moderated
// and sends it to flite, and the speaker starts playing. The server holds back the rest of
// the reply until the test has seen the first audio, so "the first sentence is heard before
// the last token is sent" is checked without any timing assumption: a pipeline that waited
// for the whole reply would never produce audio while the server holds.
#include <vita_test/fake_openai_server.hpp>

#include "../runtime/runtime_helpers.hpp"

#include <vita_audio/sound_file.hpp>

#include <chrono>
#include <thread>

using nlohmann::json;
using vita_test::FakeOpenAiServer;
namespace fs = std::filesystem;

namespace {

const std::string kFirst = "That sounds like a lovely afternoon by the river.";
const std::string kSecond = "What made it feel so special for you, and who else was there with you?";

std::string streamed_pipeline(const fs::path& dir, const std::string& base_url, const std::string& tree_line,
                              const std::string& tree_meta) {
  const std::string exercises = std::string(VITA_SOURCE_DIR) + "/configs/exercises";
  return "[pipeline]\nname = \"streamed-reply\"\ntick_hz = 50\nplugin_paths = [\"" + std::string(VITA_PLUGIN_DIR) +
         "\"]\nlog_level = \"warn\"\n" + R"(
[[node]]
id = "language"
plugin = "language.openai"
[node.params]
base_url = ")" +
         base_url + R"("
api_key_env = ""
exercises_dir = ")" +
         exercises + R"("
timeout_ms = 120000

[[node]]
id = "safety"
plugin = "moderation.local"

[[node]]
id = "stream"
plugin = "utility.speech_stream"
inputs = { say = "tree/say", sentences = "language/sentences", played = "speaker/spoken" }
calls = { check = "safety/check" }

[[node]]
id = "voice"
plugin = "actuator.tts_flite"
inputs = { utterance = "stream/utterance" }

[[node]]
id = "speaker"
plugin = "actuator.speaker"
params = { directory = ")" +
         (dir / "robot").string() + R"(", realtime = true, speedup = 4.0 }
inputs = { audio = { from = "voice/audio", queue = 512, policy = "block" } }

[[node]]
id = "rec"
plugin = "utility.recorder"
params = { file = ")" +
         (dir / "rec.jsonl").string() + R"(" }
inputs = { in = ["speaker/events", "stream/spoken", "stream/events", "language/sentences", "tree/say", "voice/timings"] }

[tree]
root = "turn"
[tree.nodes.turn]
type = "Sequence"
children = [
  { type = "CallService", service = "language/generate", deadline_ms = 120000, store = "line", body = { fields = { action = "follow_up", exercise = "savouring", week = 2, turn = 1, coachee_text = "I walked by the river.", history = [] } } },
  { type = "Publish", topic = "say", message = "utterance", body = { text = ")" +
         tree_line + R"(", meta = )" + tree_meta + R"( } },
  { type = "WaitMessage", topic = "stream/spoken", since = "start", timeout_ms = 60000 },
]
)";
}

struct Run {
  std::vector<json> records;
  bool audio_while_held = false;
  double wav_s = -1;  // the first utterance's file
};

// Streams `reply` word by word (40 ms a word), holding back everything after the first
// `hold_after_words` words until the speaker has started (or 60 s have passed).
Run run_streamed(const std::string& reply, std::size_t hold_after_words, const std::string& tree_line,
                 const std::string& tree_meta = "\"{line.meta}\"") {
  FakeOpenAiServer server;
  auto stream = FakeOpenAiServer::chat_stream(FakeOpenAiServer::word_deltas(reply));
  stream.piece_delay = std::chrono::milliseconds(40);
  stream.hold_at = 1 + hold_after_words;  // pieces[0] is the role
  server.enqueue("/v1/chat/completions", stream);
  vita_test::TempDir dir;
  const auto file = dir.write("p.toml", streamed_pipeline(dir.path(), server.base_url(), tree_line, tree_meta));
  auto runtime = vita_test::make_runtime(file);
  runtime->start();
  Run run;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    if (fs::exists(dir.path() / "robot" / "utterance-0001.wav")) {
      run.audio_while_held = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  server.release();
  const auto outcome = runtime->wait();
  INFO("stop reason: " << runtime->stop_reason());
  CHECK(outcome == vita::core::RunOutcome::tree_success);
  for (const auto& line : vita_test::read_lines(dir.path() / "rec.jsonl")) run.records.push_back(json::parse(line));
  if (fs::exists(dir.path() / "robot" / "utterance-0001.wav")) {
    const auto wav = vita::audio::read_sound_file(dir.path() / "robot" / "utterance-0001.wav");
    run.wav_s = static_cast<double>(wav.samples.size()) / wav.rate;
  }
  return run;
}

std::vector<json> from(const std::vector<json>& records, const std::string& source, const std::string& label = "") {
  std::vector<json> out;
  for (const auto& r : records)
    if (r["source"] == source && (label.empty() || r["body"].value("label", "") == label)) out.push_back(r);
  return out;
}

}  // namespace

TEST_CASE("a streamed reply is spoken from its first sentence while the rest is still being generated",
          "[audio][streaming][openai][flite]") {
  const std::string reply = kFirst + " " + kSecond;
  // Held two words into the second sentence: the first is complete, the reply is not.
  const Run run = run_streamed(reply, FakeOpenAiServer::word_deltas(kFirst).size() + 2, "{line.text}");
  CHECK(run.audio_while_held);

  // One utterance for the whole reply, both sentences moderated and spoken, in order.
  const auto starts = from(run.records, "speaker/events", "playback_start");
  REQUIRE(starts.size() == 1);
  const auto sent = from(run.records, "stream/events", "sentence");
  REQUIRE(sent.size() == 2);
  CHECK(sent[0]["body"]["data"]["text"] == kFirst);
  CHECK(sent[1]["body"]["data"]["text"] == kSecond);
  const auto timings = from(run.records, "voice/timings");
  REQUIRE(timings.size() == 2);
  CHECK(timings[1]["body"]["data"]["offset_s"].get<double>() > 1.0);  // the second follows the first in one line
  // The first audio left before the reply was complete (the tree's line comes after it).
  const auto said = from(run.records, "tree/say");
  REQUIRE(said.size() == 1);
  CHECK(starts[0]["t_steady_ns"].get<std::int64_t>() < said[0]["t_steady_ns"].get<std::int64_t>());

  // The tree hears once that the line was said, with the whole line.
  const auto spoken = from(run.records, "stream/spoken");
  REQUIRE(spoken.size() == 1);
  const json& d = spoken[0]["body"]["data"];
  CHECK(d["text"] == reply);
  CHECK(d["streamed"] == true);
  CHECK(d["sentences"] == 2);
  CHECK(d["interrupted"] == false);
  CHECK(run.wav_s == Approx(d["seconds"].get<double>()).margin(0.01));
  CHECK(run.wav_s > 4.0);  // both sentences
}

TEST_CASE("a streamed sentence that moderation flags is not spoken", "[audio][streaming][openai][flite]") {
  const std::string flagged = "Some people say they want to kill myself when it rains.";
  const std::string reply = kFirst + " " + flagged + " " + kSecond;
  // The tree keeps the line (as if its own check had passed): the stream says its replacement
  // instead of the flagged sentence and what follows it.
  const Run run = run_streamed(reply, FakeOpenAiServer::word_deltas(kFirst).size() + 2, "{line.text}");
  const auto flags = from(run.records, "stream/events", "sentence_flagged");
  REQUIRE(flags.size() == 1);
  CHECK(flags[0]["body"]["data"]["index"] == 1);
  std::vector<std::string> synthesised;
  for (const auto& t : from(run.records, "voice/timings")) synthesised.push_back(t["body"]["data"]["text"]);
  CHECK(synthesised == std::vector<std::string>{kFirst, "Let's take a moment and continue with the exercise."});
  const auto spoken = from(run.records, "stream/spoken");
  REQUIRE(spoken.size() == 1);
  CHECK(spoken[0]["body"]["data"]["flagged_sentence"] == 1);
  CHECK(spoken[0]["body"]["data"]["text"] == reply);  // the record keeps the line the tree said
}

TEST_CASE("when the tree replaces a streamed reply, the replacement ends the line",
          "[audio][streaming][openai][flite]") {
  const std::string reply = kFirst + " " + kSecond;
  const std::string safe = "Thank you for sharing that with me.";
  // As the session tree's safe_line_instead does: the line's meta no longer names the reply.
  const Run run = run_streamed(reply, FakeOpenAiServer::word_deltas(kFirst).size() + 2, safe, "{ kind = \"safe\" }");
  std::vector<std::string> synthesised;
  for (const auto& t : from(run.records, "voice/timings")) synthesised.push_back(t["body"]["data"]["text"]);
  // The first sentence was already being said; what had not been said is the tree's line.
  REQUIRE(!synthesised.empty());
  CHECK(synthesised.front() == kFirst);
  CHECK(synthesised.back() == safe);
  const auto spoken = from(run.records, "stream/spoken");
  REQUIRE(spoken.size() == 1);
  CHECK(spoken[0]["body"]["data"]["replaced"] == true);
  CHECK(spoken[0]["body"]["data"]["text"] == safe);
}
