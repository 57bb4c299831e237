// The robot's own voice stays out of the coachee's turns, over a whole spoken session.
//
// The shipped speaking half (configs/robots/speak/voice.toml: flite's slt voice into
// actuator.speaker, here without a sound card, playing in real time) and the shipped ears and
// echo gate (configs/robots/listen/parts/: pocketsphinx, detector.vad as `coachee`, gated by
// robot/played, barge-in to the speaker's control), listening in a simulated room
// (sensor.simulated_microphone) instead of an ALSA device. Everything the speaker plays comes
// back into the room at a loudspeaker's level and delay, with the room's reverberation. The
// coachee answers aloud with flite's awb voice (the echo gate and barge-in were tuned on rms),
// and once speaks over the robot's first decided reply. The pre-scripted session runs to its
// closing line with `vita run`.
#include "../audio/audio_helpers.hpp"

#include <algorithm>
#include <sstream>

using audio_test::json;
using audio_test::TempDir;
namespace fs = std::filesystem;

namespace {

const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";

// What the coachee says, one utterance per turn, in order. The second is said over the robot's
// first decided reply (the interruption), so the script has nothing to say when the tree then
// listens for it.
const std::vector<std::string> kSaid = {
    "On Saturday I helped my neighbour plant tomatoes and beans in the big garden behind her house.",
    "Sorry to cut in, but the garden was full of bees that day.",
    "She gave me a jar of honey to say thank you.",
    "I felt useful and a little tired.",
    "On Tuesday my daughter phoned me from abroad.",
    "We planned a trip for the summer.",
    "I am looking forward to it.",
    "Thank you, that was a good talk.",
};
constexpr std::size_t kInterruption = 1;
// The interruption's words after the ones said over the robot's line ("Sorry to cut in, but"):
// with the robot as loud as the coachee or louder, the suppressor that keeps its voice out takes
// most of those down with it, so a canceller's session asks that the rest be heard right.
const std::string kInterruptionRest = "the garden was full of bees that day.";
struct Room {
  double echo_db = -20.0;  // the robot's voice at the microphone, relative to what it played
  bool gate = true;
  std::string extra_sets;
  // The room runs twice as fast as the wall clock (a session takes about a minute, not two).
  // The echo gate's window is wall-clock time (the reference and the microphone meet in wall
  // time): of its default 300 ms, the 120 ms that cover the loudspeaker's delay are room time
  // and shrink with the speedup; the rest covers the bus's and the scheduler's lateness, which
  // do not.
  double speedup = 2.0;
  // The echo canceller (configs/robots/listen/parts/echo-canceller.toml) between the room's
  // microphone (then `mic_raw`) and the ears; the level gate behind it keeps its default.
  bool canceller = false;
  // Another room: the loudspeaker's delay and the room's reverberation (see below).
  double delay_ms = 120.0, rt60_ms = 400.0;
};

std::string toml_list(const std::vector<std::string>& items) {
  std::string out = "[";
  for (std::size_t i = 0; i < items.size(); ++i) out += (i ? ", \"" : "\"") + items[i] + "\"";
  return out + "]";
}

std::string session_pipeline(const fs::path& dir, const Room& room) {
  std::string p = "include = [";
  for (const char* f :
       {"parts/session-nodes.toml", "parts/session-tree.toml", "policies/scripted.toml", "language/template.toml",
        "safety/local.toml", "robots/speak/voice.toml", "robots/listen/parts/hearing.toml",
        room.canceller ? "robots/listen/parts/echo-canceller.toml" : "robots/listen/parts/echo-gate.toml",
        "robots/parts/barge-in.toml"})
    p += "\"" + (kConfigs / f).string() + "\", ";
  p += "]\n\n" + audio_test::pipeline_header("echo-session");
  p += "[[node]]\nid = \"answers\"\nplugin = \"sensor.text_script\"\ninputs = { next = \"tree/listen\" }\n";
  std::vector<std::string> answers = kSaid;
  answers[kInterruption] = "";  // an empty text is no audio: the interruption was the answer
  p += "[node.params]\ntriggered = true\nlines = " + toml_list(answers) + "\n\n";
  // Two events per robot line (playback_start, playback_end): greeting, explanation, first
  // question, then the first decided reply, whose start is the seventh.
  std::vector<std::string> interrupt(6, "");
  interrupt.push_back(kSaid[kInterruption]);
  p += "[[node]]\nid = \"interrupter\"\nplugin = \"sensor.text_script\"\ninputs = { next = \"robot/events\" }\n"
       "[node.params]\ntriggered = true\nlines = " +
       toml_list(interrupt) + "\n\n";
  p += "[[node]]\nid = \"coachee_voice\"\nplugin = \"actuator.tts_flite\"\nparams = { voice = \"awb\" }\n"
       "inputs = { text = [\"answers/text\", \"interrupter/text\"] }\n\n";
  p += "[[node]]\nid = \"" + std::string(room.canceller ? "mic_raw" : "mic") +
       "\"\nplugin = \"sensor.simulated_microphone\"\nparams = { noise_db = -60.0 }\n"
       "inputs = { in = { from = \"coachee_voice/audio\", queue = 512, policy = \"block\" }, echo = { from = "
       "\"robot/played\", queue = 4096, policy = \"block\" } }\n\n";
  p += "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" + (dir / "rec.jsonl").string() +
       "\" }\ninputs = { in = [{ from = \"tree/say\", queue = 64 }, { from = \"robot/spoken\", queue = 64 }, "
       "{ from = \"coachee/barge_in\", queue = 64 }, { from = \"coachee/end_of_turn\", queue = 64 }] }\n";
  return p;
}

struct Session {
  std::vector<json> records;  // the recorder's: robot lines, spoken, barge-ins, ends of turn
  std::vector<json> turns;    // the session record's turns.jsonl
  json meta;                  // its session.json
  bool completed = false;     // vita run exited 0
  std::string log;            // vita run's
};

Session run_session(const TempDir& dir, const Room& room, bool must_complete = true) {
  const fs::path pipeline = dir.write("session.toml", session_pipeline(dir.path(), room));
  const std::string room_mic = room.canceller ? "mic_raw" : "mic";
  auto set = [](const std::string& kv) { return " --set " + vita::test::shell_quote(kv); };
  const std::string window_ms = std::to_string(static_cast<int>(180 + 120 / room.speedup));
  const std::string tail_ms = std::to_string(static_cast<int>(300 / room.speedup));  // delay and reverberation
  std::string sets = set("session.records=\"" + (dir.path() / "records").string() + "\"") +
                     set("robot.directory=\"" + (dir.path() / "robot").string() + "\"") + set("robot.device=\"\"") +
                     set("robot.realtime=true") + set("robot.speedup=" + std::to_string(room.speedup)) +
                     set(room_mic + ".speedup=" + std::to_string(room.speedup)) +
                     set(room_mic + ".echo_gain_db=" + std::to_string(room.echo_db)) +
                     set(room_mic + ".echo_delay_ms=" + std::to_string(room.delay_ms)) +
                     set(room_mic + ".echo_rt60_ms=" + std::to_string(room.rt60_ms)) +
                     // Played audio the bus brings up to 100 ms late still goes where its stamp
                     // says (the room sped up leaves the echo 60 ms of wall clock).
                     set(room_mic + ".latency_ms=100") +

                     // The coupling as a lab measures it: within 3 dB, on the safe side. Behind
                     // the canceller, the gate's default.
                     (room.canceller ? set("mic.speedup=" + std::to_string(room.speedup))
                                     : set("coachee.echo_gain_db=" + std::to_string(room.echo_db + 3.0))) +
                     set("coachee.echo_window_ms=" + window_ms) + set("coachee.echo_tail_ms=" + tail_ms) +
                     // A busy machine with the room sped up: the words may take longer than 3 s.
                     set("coachee.wait_for_transcript_ms=10000") + set("pipeline.stop_deadline_ms=20000") +
                     set(std::string("coachee.echo_gate=") + (room.gate ? "true" : "false")) +
                     // The first decided reply summarises the long first answer (some 8 s of
                     // speech, where a follow-up question is some 3.5): the interruption, made
                     // when that line starts and synthesised first, then lands well inside it
                     // however late a busy machine makes it.
                     set("policy.sequence=[\"summarise\", \"follow_up\", \"new_episode\"]") + room.extra_sets;
  // VITA_ECHO_TRACE=1 (with VITA_TEST_KEEP=1): the canceller's trace in the session's folder.
  if (const char* trace = std::getenv("VITA_ECHO_TRACE"); room.canceller && trace && std::string(trace) == "1")
    sets += set("mic.trace=\"" + (dir.path() / "trace").string() + "\"");
  // A session whose coachee is never heard asks once more after answer_timeout_ms and then
  // closes as no_answer (which the checks report as not completed): a minute here, where an
  // answer comes within seconds of the robot's line. SIGINT after 300 s, some four times what a
  // session takes, is the backstop.
  sets += set("blackboard.answer_timeout_ms=60000");
  const auto r =
      vita::test::run_command("env VITA_PLUGIN_PATH= timeout -s INT 300 " + vita::test::shell_quote(VITA_EXE) +
                              " run " + vita::test::shell_quote(pipeline.string()) + " --coachee E01 --week 2" + sets);
  std::ofstream(dir.path() / "vita-run.log") << r.out;  // kept with VITA_TEST_KEEP=1
  Session s;
  s.log = r.out;
  s.records = audio_test::read_records(dir.path() / "rec.jsonl");
  s.completed = r.status == 0;
  if (!must_complete && !s.completed) return s;
  INFO(r.out);
  REQUIRE(r.status == 0);
  std::vector<fs::path> sessions;
  for (const auto& e : fs::directory_iterator(dir.path() / "records" / "E01")) sessions.push_back(e.path());
  REQUIRE(sessions.size() == 1);
  s.turns = audio_test::read_records(sessions[0] / "turns.jsonl");
  std::ifstream meta(sessions[0] / "session.json");
  s.meta = json::parse(meta);
  return s;
}

// Word errors of `heard` against `said`, per word said.
double error_rate(const std::string& said, const std::string& heard) {
  const auto reference = audio_test::normalised_words(said);
  return static_cast<double>(audio_test::word_errors(reference, audio_test::normalised_words(heard))) /
         static_cast<double>(std::max<std::size_t>(1, reference.size()));
}

// Word errors of the end of `heard` against `said`, per word said: of the ending of `heard` that
// matches `said` best. (Its last words, as many as `said` has, counted a recogniser's "phil of
// these" for "full of bees" as five errors of eight when it merged them into "philippines": the
// two words before them came into the window.)
double ending_error_rate(const std::string& said, const std::string& heard) {
  const auto reference = audio_test::normalised_words(said);
  const auto words = audio_test::normalised_words(heard);
  std::size_t best = reference.size();
  for (std::size_t from = 0; from <= words.size(); ++from)
    best = std::min(
        best, audio_test::word_errors(
                  reference, std::vector<std::string>(words.begin() + static_cast<std::ptrdiff_t>(from), words.end())));
  return static_cast<double>(best) / static_cast<double>(std::max<std::size_t>(1, reference.size()));
}

// Everything in the session that says the robot's voice was taken for the coachee, or the
// coachee was not heard; empty when the robot's voice stayed out of the coachee's turns.
std::vector<std::string> echo_problems(const Session& s, bool loud_overlap = false) {
  std::vector<std::string> problems;
  // The robot's lines said before each turn ended (later ones may quote the turn: "In other
  // words, ...").
  std::vector<std::vector<std::string>> lines_before;
  std::vector<std::string> said_so_far;
  for (const auto& r : s.records) {
    if (r["type"] == "utterance") said_so_far.push_back(r["body"]["text"].get<std::string>());
    if (r["type"] == "event" && r["body"]["label"] == "end_of_turn") lines_before.push_back(said_so_far);
  }
  const auto turns = audio_test::with_label(s.records, "end_of_turn");
  const auto barge_ins = audio_test::with_label(s.records, "barge_in");
  const auto spoken = audio_test::with_label(s.records, "spoken");

  // One turn per utterance the coachee said, and one barge-in: theirs.
  if (turns.size() != kSaid.size())
    problems.push_back(std::to_string(turns.size()) + " coachee turns for " + std::to_string(kSaid.size()) +
                       " utterances");
  if (barge_ins.size() != 1) problems.push_back(std::to_string(barge_ins.size()) + " barge-ins for 1");
  // Only the line the coachee spoke over was stopped (the fourth: greeting, explanation, first
  // question, first decided reply), and most of it was never played. Its whole length is the
  // robot's voice (flite's slt) saying its text: what the speaker had received when it stopped
  // is not, as the line is synthesised while it plays, and on a busy machine only the first
  // half second of it had come when the coachee's interruption stopped it.
  std::vector<std::string> utterances;
  for (const auto& r : s.records)
    if (r["type"] == "utterance") utterances.push_back(r["body"]["text"].get<std::string>());
  for (std::size_t i = 0; i < spoken.size(); ++i) {
    const json& d = spoken[i]["body"]["data"];
    const bool interrupted = d.value("interrupted", false);
    if (interrupted != (i == 3))
      problems.push_back("robot line " + std::to_string(i + 1) + (interrupted ? " was stopped" : " was not stopped") +
                         ": " + d.dump());
    if (i == 3 && interrupted && i < utterances.size()) {
      const TempDir scratch;
      const auto whole = audio_test::flite_say(scratch.path() / "line.wav", utterances[i], "slt");
      const double whole_s = static_cast<double>(whole.frames()) / whole.rate;
      if (d["seconds"].get<double>() > whole_s - 1.0)
        problems.push_back("the interrupted line played to its end (" + std::to_string(whole_s) +
                           " s as a whole): " + d.dump());
    }
  }
  // Each turn is what the coachee said, not what the robot said: nearer in words to the
  // utterance than to any robot line, and most of its words right.
  for (std::size_t i = 0; i < turns.size(); ++i) {
    const json& d = turns[i]["body"]["data"];
    const std::string heard = d["text"].get<std::string>();
    const double own = i < kSaid.size() ? error_rate(kSaid[i], heard) : 1.0;
    // Most of the words right: for the interruption over a loud robot, those said after it.
    const double right = loud_overlap && i == kInterruption ? ending_error_rate(kInterruptionRest, heard) : own;
    double robot = 1e9;
    std::string nearest;
    for (const auto& line : lines_before[i]) {
      // Against the robot line's words as far as the turn has words (an echo is a fragment).
      const auto words = audio_test::normalised_words(line);
      const auto heard_n = std::max<std::size_t>(1, audio_test::normalised_words(heard).size());
      for (std::size_t from = 0; from < words.size(); ++from) {
        std::string piece;
        for (std::size_t k = from; k < std::min(words.size(), from + heard_n); ++k) piece += words[k] + " ";
        const double e = error_rate(piece, heard);
        if (e < robot) {
          robot = e;
          nearest = line;
        }
      }
    }
    if (!(own < robot) || right > 0.5)
      problems.push_back("turn " + std::to_string(i + 1) + " heard \"" + heard + "\": " + std::to_string(own) +
                         " errors per word against \"" + (i < kSaid.size() ? kSaid[i] : "") + "\", " +
                         std::to_string(robot) + " against the robot's \"" + nearest + "\"");
    // Only the interruption began while the robot spoke; every other answer after its line.
    const bool barged = d.value("barge_in", false);
    if (barged != (i == kInterruption))
      problems.push_back("turn " + std::to_string(i + 1) + (barged ? " is" : " is not") + " a barge-in: " + d.dump());
    if (i != kInterruption && d["silence_s"].get<double>() <= 0.0)
      problems.push_back("turn " + std::to_string(i + 1) + " began before the robot's line ended: " + d.dump());
  }
  // The session record has the same: every answer measured from the audio, the barge-in on the
  // answer to the line it cut short.
  if (!s.completed || !s.meta.is_object() || s.meta.value("end_reason", std::string()) != "completed")
    problems.push_back("the session did not complete: " + s.meta.dump());
  if (s.turns.size() != kSaid.size())
    problems.push_back(std::to_string(s.turns.size()) + " turns in the record for " + std::to_string(kSaid.size()));
  for (std::size_t i = 0; i < s.turns.size(); ++i) {
    const bool barged = s.turns[i].value("barge_in", false);
    if (barged != (i == kInterruption))
      problems.push_back("recorded turn " + std::to_string(i) + " barge_in " + (barged ? "true" : "false"));
  }
  if (!s.turns.empty() && !s.turns[0]["spoken"].value("interrupted", false))
    problems.push_back("the record does not show the first decided reply as interrupted: " + s.turns[0].dump());
  return problems;
}

}  // namespace

// voice.toml's gate is checked with its graph in tests/audio/test_voice_demo.cpp.
TEST_CASE("echo: the listening half for robots with their own TTS is gated by their playback events",
          "[echo][config]") {
  TempDir dir;
  std::string events = "include = [";
  for (const char* f :
       {"parts/session-nodes.toml", "parts/session-tree.toml", "policies/scripted.toml", "language/template.toml",
        "safety/local.toml", "robots/speak/voice.toml", "robots/listen/microphone-events.toml"})
    events += "\"" + (kConfigs / f).string() + "\", ";
  const fs::path file = dir.write("events.toml", events + "]\n");
  const auto graph =
      vita::test::run_command("env VITA_PLUGIN_PATH=" + vita::test::shell_quote(VITA_PLUGIN_DIR) + " " +
                              vita::test::shell_quote(VITA_EXE) + " graph " + vita::test::shell_quote(file.string()));
  INFO(graph.out);
  REQUIRE(graph.status == 0);
  CHECK(graph.out.find("\"robot\":\"o_events\" -> \"coachee\":\"i_playback\"") != std::string::npos);
  CHECK(graph.out.find("\"mic\":\"o_audio\" -> \"coachee\":\"i_audio\"") != std::string::npos);
  CHECK(graph.out.find("i_reference\"") == std::string::npos);
}

TEST_CASE("echo: over a whole spoken session no robot line becomes a coachee turn and a barge-in is still heard",
          "[echo][session][flite]") {
  TempDir dir;
  const Session s = run_session(dir, {});
  const auto problems = echo_problems(s);
  for (const auto& p : problems) UNSCOPED_INFO(p);
  CHECK(problems.empty());
}

// The same session with the gate off: the robot's voice comes back loud enough to be taken for
// the coachee, so the checks above can fail. The speaker ignores barge-ins, so the robot says
// every line to its end and its echo has the time to become turns.
TEST_CASE("echo: without the echo gate the same session takes the robot's voice for the coachee",
          "[echo][session][flite]") {
  TempDir dir;
  Room room;
  room.gate = false;
  room.extra_sets = " --set robot.on_barge_in=ignore";
  // Every word the robot says is then speech to decode: at the room's own pace, so that the
  // recogniser keeps up on a busy machine. The session need not get to its end.
  room.speedup = 1.0;
  const Session s = run_session(dir, room, false);
  const auto problems = echo_problems(s);
  for (const auto& p : problems) UNSCOPED_INFO(p);
  CHECK(!problems.empty());
  // The robot's words among the coachee's: some turn is nearer a robot line than what was said.
  bool robot_words = false;
  for (const auto& p : problems) robot_words = robot_words || p.find("against the robot's") != std::string::npos;
  CHECK(robot_words);
}

// A whole session through the echo canceller in `room`: the robot kept out, the barge-in heard.
static void check_canceller_session(Room room) {
  TempDir dir;
  room.canceller = true;
  const Session s = run_session(dir, room);
  const auto problems = echo_problems(s, room.echo_db >= 0.0);
  for (const auto& p : problems) UNSCOPED_INFO(p);
  // A machine too busy for the room (the robot's voice reaching it late) says so in the log: a
  // failure is reported with it, and is still a failure.
  if (!problems.empty()) {
    std::istringstream lines(s.log);
    for (std::string line; std::getline(lines, line);)
      if (line.find("came after the room had published") != std::string::npos) UNSCOPED_INFO("the room: " << line);
  }
  CHECK(problems.empty());
}

// The canceller is the listening half of the robot files whose microphone hears their
// loudspeaker (configs/robots/voice.toml, webface.toml, qtrobot-speaker.toml), so it must hold
// from a quiet echo to a loud one, and in a room it was not tuned on. The sessions at -20, 0 and
// +10 dB are [aec-alone]: ctest runs them in one entry, alone on the machine
// (tests/CMakeLists.txt), since the room plays in real time and a session beside another test on
// 2 cores once had its robot's voice reach the room up to 1.9 s late. The other room is not yet
// dependable enough for the suite (its interruption is sometimes heard a second late while the
// canceller's ERLE is low); `test_echo "[aec-session]"` runs all four and the level gate's session
// at +10 dB. Counts of whole runs, one at a time, are in the canceller's README.
//
// A loudspeaker that comes back quietly (-20 dB, the level gate's own session above):
TEST_CASE("echo: with the echo canceller, a quiet loudspeaker (-20 dB) keeps the robot out and hears a barge-in",
          "[.aec-alone][aec-session][echo][aec][flite]") {
  check_canceller_session(Room{});
}

// A loudspeaker as loud at the microphone as what it played (a laptop's own speaker beside its
// microphone): no level gate can hear a coachee over that (at -10 dB a normal voice can no
// longer barge in); the echo canceller in front of the ears removes the echo, and the gate
// behind it keeps its default.
TEST_CASE("echo: with the echo canceller, a loudspeaker at 0 dB coupling keeps the robot out and hears a barge-in",
          "[.aec-alone][aec-session][echo][aec][flite]") {
  Room room;
  room.echo_db = 0.0;
  check_canceller_session(room);
}

// 10 dB louder (a QTrobot's head, a laptop at full volume): the interruption is 10 dB under the
// robot's echo. Until the gate behind the canceller asked for 6 dB over the echo left for 120 ms
// (it asked for 12 for 60 ms), the coachee stood just under it, and in 1 run of 3 the barge-in
// was heard over a second late and the interruption's words misheard.
TEST_CASE("echo: with the echo canceller, a loudspeaker at +10 dB coupling keeps the robot out and hears a barge-in",
          "[.aec-alone][aec-session][echo][aec][flite]") {
  Room room;
  room.echo_db = 10.0;
  check_canceller_session(room);
}

// A room the canceller was not tuned on: a longer way to the loudspeaker (a sound server's
// buffers: 200 ms) and a livelier room (rt60 600 ms), at +5 dB. With a 400 ms filter the room's
// tail past it opened false barge-ins, most often in the pause after "grateful for." in the
// closing line; the default filter is 600 ms since.
TEST_CASE(
    "echo: with the echo canceller, another room (200 ms, rt60 600 ms, +5 dB) keeps the robot out and hears a "
    "barge-in",
    "[.aec-session][echo][aec][flite]") {
  Room room;
  room.echo_db = 5.0;
  room.delay_ms = 200.0;
  room.rt60_ms = 600.0;
  check_canceller_session(room);
}

// The level gate alone, at the coupling the canceller's tests use: the coachee's barge-in is not
// heard, or the robot's voice is taken for theirs. Hidden ([.aec-session]): its coachee is never
// heard, so the session closes as no_answer two minutes after the line they spoke over.
TEST_CASE("echo: without the canceller a level gate at +10 dB coupling does not hear the coachee over the robot",
          "[.aec-session][echo][aec][flite]") {
  TempDir dir;
  Room room;
  room.echo_db = 10.0;
  const Session s = run_session(dir, room, false);
  const auto problems = echo_problems(s);
  for (const auto& p : problems) UNSCOPED_INFO(p);
  CHECK(!problems.empty());
}
