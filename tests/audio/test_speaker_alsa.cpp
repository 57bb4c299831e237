// actuator.speaker's ALSA playback path, on alsa-lib's "null" PCM (device "null"): a real
// ALSA stream that takes what it is given and plays it nowhere, so it runs on a machine
// without a sound card. Its buffer takes one buffer's worth per write and reports nothing as
// pending, so lines play faster than real time here; what is checked does not depend on the
// pace: the playback events, the `played` output against what ALSA was given, the WAV file
// written alongside, and a barge-in that stops a line which cannot end before it (its end
// mark is held back by the tree until after the stop).
#include "../runtime/runtime_helpers.hpp"

#include <vita_audio/sound_file.hpp>

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

// The speaker on device "null" (and writing WAV files), fed by flite; the tree is one
// Sequence of `children` (TOML inline tables, one a line).
std::string speaker_pipeline(const fs::path& dir, const std::string& children, bool control = false) {
  return vita_test::real_plugins_header("speaker-alsa") + "tick_hz = 50\n" + R"(
[[node]]
id = "voice"
plugin = "actuator.tts_flite"
inputs = { utterance = "tree/say" }

[[node]]
id = "speaker"
plugin = "actuator.speaker"
params = { device = "null", latency_ms = 100, directory = ")" +
         (dir / "robot").string() + R"(" }
inputs = { audio = { from = "voice/audio", queue = 512, policy = "block" })" +
         std::string(control ? ", control = \"tree/control\"" : "") + R"( }

[[node]]
id = "rec"
plugin = "utility.recorder"
params = { file = ")" +
         (dir / "rec.jsonl").string() + R"(" }
inputs = { in = ["speaker/events", "speaker/spoken", { from = "speaker/played", queue = 4096, policy = "block" }, { from = "voice/audio", queue = 4096, policy = "block" }] }

)" + "[tree]\nroot = \"say\"\n[tree.nodes.say]\ntype = \"Sequence\"\nchildren = [\n" +
         children + "]\n";
}

std::vector<json> run(const fs::path& pipeline, const fs::path& records) {
  auto runtime = vita_test::make_runtime(pipeline);
  runtime->start();
  const auto outcome = runtime->wait();
  INFO("stop reason: " << runtime->stop_reason());
  REQUIRE(outcome == vita::core::RunOutcome::tree_success);
  std::vector<json> out;
  for (const auto& line : vita_test::read_lines(records)) out.push_back(json::parse(line));
  return out;
}

std::vector<json> events(const std::vector<json>& records, const std::string& source, const std::string& label) {
  std::vector<json> out;
  for (const auto& r : records)
    if (r["source"] == source && r["body"].value("label", "") == label) out.push_back(r["body"]["data"]);
  return out;
}

// Frames carried by the audio chunks of `source` (float32 samples in the chunk's blob).
std::size_t frames_of(const std::vector<json>& records, const std::string& source, const std::string& utterance) {
  std::size_t bytes = 0;
  for (const auto& r : records) {
    if (r["source"] != source || r["body"].value("utterance", "") != utterance || !r.contains("blob_bytes")) continue;
    for (const auto& b : r["blob_bytes"]) bytes += b.get<std::size_t>();
  }
  return bytes / sizeof(float);  // mono
}

}  // namespace

TEST_CASE("actuator.speaker plays a line on ALSA's null device: events, `played` and the file agree",
          "[audio][speaker][alsa][flite]") {
  vita_test::TempDir dir;
  const auto file = dir.write(
      "p.toml",
      speaker_pipeline(
          dir.path(),
          R"(  { type = "Publish", topic = "say", message = "utterance", body = { text = "Let's take a moment to notice three good things from today." } },
  { type = "WaitMessage", topic = "speaker/spoken", timeout_ms = 60000 },
)"));
  const auto records = run(file, dir.path() / "rec.jsonl");
  const auto start = events(records, "speaker/events", "playback_start");
  const auto end = events(records, "speaker/events", "playback_end");
  const auto spoken = events(records, "speaker/spoken", "spoken");
  REQUIRE(start.size() == 1);
  REQUIRE(end.size() == 1);
  REQUIRE(spoken.size() == 1);
  const std::string id = start[0]["utterance"];
  CHECK(end[0]["utterance"] == id);
  CHECK(end[0]["interrupted"] == false);
  const int rate = end[0]["rate"];
  // Everything synthesised went to ALSA, and `played` carries exactly that.
  const std::size_t synthesised = frames_of(records, "voice/audio", id);
  REQUIRE(synthesised > static_cast<std::size_t>(rate));  // more than a second of speech
  CHECK(frames_of(records, "speaker/played", id) == synthesised);
  CHECK(end[0]["seconds"].get<double>() == Approx(static_cast<double>(synthesised) / rate).margin(1e-6));
  CHECK(spoken[0]["seconds"] == end[0]["seconds"]);
  const auto wav = vita::audio::read_sound_file(end[0]["file"].get<std::string>());
  CHECK(wav.samples.size() == synthesised);
}

TEST_CASE("actuator.speaker on ALSA's null device stops a line at a barge-in and drops the rest of it",
          "[audio][speaker][alsa][barge_in][flite]") {
  vita_test::TempDir dir;
  // The first piece of a streamed line (meta.final = false): the speaker keeps the line open
  // for more, so it is still playing whenever the barge-in comes. The rest of the line comes
  // after the stop and must not be heard; a later line is played normally.
  const auto file = dir.write(
      "p.toml",
      speaker_pipeline(
          dir.path(),
          R"(  { type = "Publish", topic = "say", message = "utterance", body = { text = "That sounds like a lovely afternoon by the river.", meta = { line = "held", final = false } } },
  { type = "WaitMessage", topic = "speaker/events", match = { label = "playback_start" }, timeout_ms = 60000 },
  { type = "Publish", topic = "control", message = "event", body = { label = "barge_in", data = { t_s = 1.5 } } },
  { type = "WaitMessage", topic = "speaker/spoken", timeout_ms = 60000 },
  { type = "Publish", topic = "say", message = "utterance", body = { text = "What made it so special for you?", meta = { line = "held", final = true } } },
  { type = "Publish", topic = "say", message = "utterance", body = { text = "Go on.", meta = { line = "next", final = true } } },
  { type = "WaitMessage", topic = "speaker/spoken", timeout_ms = 60000 },
)",
          true));
  const auto records = run(file, dir.path() / "rec.jsonl");
  const auto start = events(records, "speaker/events", "playback_start");
  const auto end = events(records, "speaker/events", "playback_end");
  REQUIRE(start.size() == 2);
  REQUIRE(end.size() == 2);
  CHECK(start[0]["utterance"] == "held");
  CHECK(end[0]["utterance"] == "held");
  CHECK(end[0]["interrupted"] == true);
  CHECK(end[0]["barge_in"]["label"] == "barge_in");
  CHECK(end[0]["barge_in"]["source"] == "tree/control");
  const int rate = end[0]["rate"];
  // What `played` carried of the stopped line is what the speaker says was heard (the null
  // device holds nothing back, so nothing in its buffer went unheard), and the second
  // sentence, which came after the stop, is in neither.
  const std::size_t played = frames_of(records, "speaker/played", "held");
  CHECK(end[0]["seconds"].get<double>() == Approx(static_cast<double>(played) / rate).margin(1e-6));
  // The held line's audio published before the stop, and after it (its second sentence).
  std::int64_t stopped_at = 0;
  for (const auto& r : records)
    if (r["source"] == "speaker/events" && r["body"]["label"] == "playback_end" && !stopped_at)
      stopped_at = r["t_steady_ns"].get<std::int64_t>();
  std::size_t before = 0, after = 0;
  bool end_mark_after = false;
  for (const auto& r : records) {
    if (r["source"] != "voice/audio" || r["body"].value("utterance", "") != "held") continue;
    std::size_t bytes = 0;
    for (const auto& b : r.value("blob_bytes", json::array())) bytes += b.get<std::size_t>();
    const bool later = r["t_steady_ns"].get<std::int64_t>() > stopped_at;
    (later ? after : before) += bytes / sizeof(float);
    if (later && r["body"].value("end", false)) end_mark_after = true;
  }
  REQUIRE(after > 0);  // the rest of the line did come, with its end mark
  CHECK(end_mark_after);
  CHECK(played <= before);
  // (The first sentence may still be being synthesised at the stop: what had arrived by then
  // lies between what was played and what had been published.)
  const double received_frames = end[0]["received_s"].get<double>() * rate;
  CHECK(received_frames >= static_cast<double>(played) - 0.5);
  CHECK(received_frames <= static_cast<double>(before) + 0.5);
  // The line after it plays from start to end.
  CHECK(start[1]["utterance"] == "next");
  CHECK(end[1]["interrupted"] == false);
  CHECK(frames_of(records, "speaker/played", "next") == frames_of(records, "voice/audio", "next"));
  CHECK(frames_of(records, "speaker/played", "next") > 0);
}
