// Barge-in: the robot says a long line through flite into a speaker that plays in real time;
// the room's microphone hears the robot's own voice back (echo) and, in some runs, the coachee
// (flite's rms voice) starting to speak over it. detector.vad must stop the robot for the
// coachee and never for the echo. Real plugins, real bus, the real `vita` binary.
#include "audio_helpers.hpp"

#include <vita_audio/sound_file.hpp>

using audio_test::json;
using audio_test::TempDir;
namespace fs = std::filesystem;

namespace {

const char* kLongLine =
    "Thank you for telling me about your walk by the river. It sounds like a calm and happy afternoon. "
    "Spending time outdoors with the people we love often brings back good memories. "
    "What else do you remember about that day?";

struct Room {
  bool coachee_interrupts = true;
  double echo_gain_db = -20.0;
  std::string vad_extra;  // more detector.vad parameters, "k = v, ..."
  std::string speaker_extra;
};

// The robot's line starts at once; the coachee (if any) starts speaking 1.5 s into it.
std::string barge_in_pipeline(const fs::path& dir, const Room& room) {
  std::string p = audio_test::pipeline_header("barge-in");
  p += "[[node]]\nid = \"voice\"\nplugin = \"actuator.tts_flite\"\nparams = { voice = \"slt\" }\n"
       "inputs = { utterance = \"tree/say\" }\n\n";
  p += "[[node]]\nid = \"robot\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" + (dir / "robot").string() +
       "\", realtime = true" + room.speaker_extra +
       " }\ninputs = { audio = { from = \"voice/audio\", queue = 512, policy = \"block\" }, control = "
       "\"coachee/barge_in\" }\n\n";
  p += "[[node]]\nid = \"coachee_voice\"\nplugin = \"actuator.tts_flite\"\nparams = { voice = \"rms\" }\n"
       "inputs = { text = \"tree/interrupt\" }\n\n";
  p += "[[node]]\nid = \"mic\"\nplugin = \"sensor.simulated_microphone\"\nparams = { whole_utterances = false, "
       "noise_db = -60.0, echo_gain_db = " +
       std::to_string(room.echo_gain_db) +
       " }\ninputs = { in = { from = \"coachee_voice/audio\", queue = 512, policy = \"block\" }, echo = { from = "
       "\"robot/played\", queue = 4096, policy = \"block\" } }\n\n";
  // The detector knows the room's coupling as a lab would measure it: within 4 dB.
  p += "[[node]]\nid = \"coachee\"\nplugin = \"detector.vad\"\nparams = { end_of_turn_silence_ms = 800, echo_gain_db "
       "= " +
       std::to_string(room.echo_gain_db + 4.0) + room.vad_extra +
       " }\ninputs = { audio = { from = \"mic/audio\", queue = 256, policy = \"block\" }, playback = \"robot/events\", "
       "reference = { from = \"robot/played\", queue = 4096, policy = \"block\" }, spoken = \"robot/spoken\" }\n\n";
  p += "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" + (dir / "rec.jsonl").string() +
       "\" }\ninputs = { in = [\"robot/events\", \"robot/spoken\", \"coachee/barge_in\", \"coachee/end_of_turn\", "
       "\"coachee/events\"] }\n\n";
  p += "[tree]\nroot = \"main\"\n\n[tree.nodes.main]\ntype = \"Sequence\"\nchildren = [\n";
  p += std::string("  { type = \"Publish\", topic = \"say\", message = \"utterance\", body = { text = \"") + kLongLine +
       "\" } },\n";
  // Without an interruption the coachee says nothing (an empty text is no audio).
  const std::string words = room.coachee_interrupts ? "Sorry, can I just say that it was my birthday?" : "";
  p += "  { type = \"Wait\", ms = 1500 },\n"
       "  { type = \"Publish\", topic = \"interrupt\", message = \"text\", body = { text = \"" +
       words + "\" } },\n";
  p += "  { type = \"WaitMessage\", topic = \"robot/spoken\", timeout_ms = 60000 },\n";
  // Time for the coachee's turn to end (or, with only echo, for a wrong one to show up).
  p += "  { type = \"Wait\", ms = 4000 },\n]\n";
  return p;
}

struct Outcome {
  std::vector<json> records;
  json spoken;        // the robot's spoken event's data
  double full_s = 0;  // the line as synthesised
  double file_s = 0;  // what the WAV file holds (what was played)
};

Outcome run_room(const Room& room) {
  TempDir dir;
  const fs::path pipeline = dir.path() / "barge-in.toml";
  std::ofstream(pipeline) << barge_in_pipeline(dir.path(), room);
  const auto r = audio_test::vita_run(pipeline);
  INFO(r.out);
  REQUIRE(r.status == 0);
  Outcome o;
  o.records = audio_test::read_records(dir.path() / "rec.jsonl");
  const auto spoken = audio_test::with_label(o.records, "spoken");
  REQUIRE(spoken.size() == 1);
  o.spoken = spoken[0]["body"]["data"];
  const auto wav = vita::audio::read_sound_file(o.spoken["file"].get<std::string>());
  o.file_s = static_cast<double>(wav.samples.size()) / wav.rate;
  // The full line's length: what the speaker had received when it stopped, or all of it.
  o.full_s = o.spoken.value("received_s", o.spoken["seconds"].get<double>());
  return o;
}

}  // namespace

// The room plays the coachee's voice as flite streams it (whole_utterances = false): an
// interruption should start as soon as its first words exist, not after the whole of it.
TEST_CASE("barge-in: the coachee speaking over the robot stops the line, and the turn is theirs",
          "[audio][barge_in][flite]") {
  const Outcome o = run_room({});
  INFO(o.spoken.dump());
  const auto barge_ins = audio_test::with_label(o.records, "barge_in");
  REQUIRE(barge_ins.size() == 1);
  CHECK(o.spoken["interrupted"] == true);
  CHECK(o.spoken["barge_in"]["label"] == "barge_in");
  // The line is about 14 s long; the coachee started 1.5 s in, so most of it was never played.
  CHECK(o.full_s > 10.0);
  CHECK(o.file_s < o.full_s - 5.0);
  CHECK(o.spoken["seconds"].get<double>() == Approx(o.file_s).margin(0.01));
  // The speech that interrupted the robot is the coachee's turn, marked as a barge-in.
  const auto turns = audio_test::with_label(o.records, "end_of_turn");
  REQUIRE(turns.size() == 1);
  CHECK(turns[0]["body"]["data"]["barge_in"] == true);
  CHECK(turns[0]["body"]["data"]["speech_s"].get<double>() > 1.0);
  // The onset was found in the audio after the robot started, before the line would have ended.
  const double onset_s = barge_ins[0]["body"]["data"]["t_s"].get<double>();
  CHECK(onset_s > 1.0);
  CHECK(onset_s < o.full_s);
}

TEST_CASE("barge-in: ducking keeps the line going at a lower level", "[audio][barge_in][flite]") {
  Room room;
  room.speaker_extra = ", on_barge_in = \"duck\", duck_db = -20.0";
  const Outcome o = run_room(room);
  INFO(o.spoken.dump());
  CHECK(audio_test::with_label(o.records, "barge_in").size() == 1);
  CHECK(o.spoken["interrupted"] == false);
  CHECK(o.spoken["ducked"] == true);
  CHECK(o.file_s == Approx(o.full_s).margin(0.01));
}

TEST_CASE("barge-in: the robot's own voice coming back from the room is not the coachee",
          "[audio][barge_in][echo][flite]") {
  Room room;
  room.coachee_interrupts = false;
  SECTION("an echo at -10 dB, gated against the played signal") {
    room.echo_gain_db = -10.0;
    const Outcome o = run_room(room);
    INFO(o.spoken.dump());
    CHECK(audio_test::with_label(o.records, "barge_in").empty());
    CHECK(audio_test::with_label(o.records, "end_of_turn").empty());
    CHECK(o.spoken["interrupted"] == false);
    CHECK(o.file_s == Approx(o.full_s).margin(0.01));
  }
  SECTION("without the gate the same echo would have stopped the robot (the check above can fail)") {
    room.echo_gain_db = -10.0;
    room.vad_extra = ", echo_gate = false";
    const Outcome o = run_room(room);
    INFO(o.spoken.dump());
    CHECK(!audio_test::with_label(o.records, "barge_in").empty());
    CHECK(o.spoken["interrupted"] == true);
  }
}

// The whole spoken session (configs/parts/session-*.toml), the robot speaking in real time
// (4x) with its echo in the room, and a coachee who speaks over the robot's first decided
// reply: the turn's record says the line was interrupted, and the speech that interrupted it
// is the next turn's answer.
TEST_CASE("barge-in: the session record shows the interrupted line, and the interruption is the coachee's turn",
          "[audio][barge_in][session][flite]") {
  TempDir dir;
  const fs::path configs = fs::path(VITA_SOURCE_DIR) / "configs";
  std::string p = "include = [\"" + (configs / "parts" / "session-nodes.toml").string() + "\", \"" +
                  (configs / "parts" / "session-tree.toml").string() + "\", \"" +
                  (configs / "language" / "template.toml").string() + "\", \"" +
                  (configs / "safety" / "local.toml").string() + "\", \"" +
                  (configs / "policies" / "scripted.toml").string() + "\"]\n\n" +
                  audio_test::pipeline_header("barge-in-session");
  p += "[[node]]\nid = \"voice\"\nplugin = \"actuator.tts_flite\"\ninputs = { utterance = \"tree/say\" }\n\n";
  p += "[[node]]\nid = \"robot\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" +
       (dir.path() / "robot").string() +
       "\", realtime = true, speedup = 4.0 }\ninputs = { audio = { from = \"voice/audio\", queue = 512, policy = "
       "\"block\" }, control = \"coachee/barge_in\" }\n\n";
  p += "[[node]]\nid = \"answers\"\nplugin = \"sensor.text_script\"\ninputs = { next = \"tree/listen\" }\n"
       "[node.params]\ntriggered = true\nlines = [\"I went for a long walk by the river with my sister on Sunday.\", "
       "\"It was sunny, and we talked for hours.\", \"I felt calm.\", \"My colleague brought me coffee.\", "
       "\"We laughed a lot.\", \"I finished a painting.\", \"I am proud of it.\", \"Thank you, this was nice.\"]\n\n";
  // Each robot line triggers twice (playback_start, playback_end): greeting, explanation,
  // first question, then the first decided reply, whose start is the 7th trigger.
  p += "[[node]]\nid = \"interrupter\"\nplugin = \"sensor.text_script\"\ninputs = { next = \"robot/events\" }\n"
       "[node.params]\ntriggered = true\nlines = [\"\", \"\", \"\", \"\", \"\", \"\", \"Sorry, can I add "
       "something? It was my birthday that day.\"]\n\n";
  p += "[[node]]\nid = \"coachee_voice\"\nplugin = \"actuator.tts_flite\"\nparams = { voice = \"rms\" }\n"
       "inputs = { text = [\"answers/text\", \"interrupter/text\"] }\n\n";
  p += "[[node]]\nid = \"mic\"\nplugin = \"sensor.simulated_microphone\"\nparams = { whole_utterances = false, "
       "noise_db = -60.0, echo_gain_db = "
       "-20.0, speedup = 4.0 }\ninputs = { in = { from = \"coachee_voice/audio\", queue = 512, policy = \"block\" }, "
       "echo = { from = \"robot/played\", queue = 4096, policy = \"block\" } }\n\n";
  p += "[[node]]\nid = \"coachee\"\nplugin = \"detector.vad\"\nparams = { echo_gain_db = -16.0 }\n"
       "inputs = { audio = { from = \"mic/audio\", queue = 256, policy = \"block\" }, text = \"answers/text\", "
       "spoken = \"robot/spoken\", playback = \"robot/events\", reference = { from = \"robot/played\", queue = 4096, "
       "policy = \"block\" } }\n";
  const fs::path pipeline = dir.path() / "session.toml";
  std::ofstream(pipeline) << p;
  const auto r = audio_test::vita_run(
      pipeline, "--coachee B01 --week 2 --set " +
                    vita::test::shell_quote("session.records=\"" + (dir.path() / "records").string() + "\""));
  INFO(r.out);
  REQUIRE(r.status == 0);
  std::vector<fs::path> sessions;
  for (const auto& e : fs::directory_iterator(dir.path() / "records" / "B01")) sessions.push_back(e.path());
  REQUIRE(sessions.size() == 1);
  const auto turns = audio_test::read_records(sessions[0] / "turns.jsonl");
  REQUIRE(turns.size() == 8);
  INFO(turns[0].dump());
  // The first decided reply was cut short, and its record says so, beside the whole line.
  const json& spoken = turns[0]["spoken"];
  CHECK(spoken["interrupted"] == true);
  CHECK(spoken["seconds"].get<double>() < spoken["received_s"].get<double>());
  CHECK(!turns[0]["line"]["text"].get<std::string>().empty());
  // The next answer began over the robot's line.
  CHECK(turns[1]["barge_in"] == true);
  // No other line was interrupted: the robot's echo never counted as the coachee.
  for (std::size_t i = 1; i + 1 < turns.size(); ++i) {
    INFO("turn " << i << ": " << turns[i].dump());
    CHECK(turns[i]["spoken"]["interrupted"] == false);
    CHECK(turns[i]["measured"] == "audio");
  }
}
