// A QTrobot speaking with VITA's voice: actuator.qtrobot with voice = "vita" (flite's audio of
// each line, written as a WAV into audio_dir and played by the robot's /qt_robot/audio/play)
// and the speak file whose robot PC's sound card plays it (actuator.speaker as `robot`, the
// QTrobot node showing the face and the arms only), each through whole sessions against a
// real roscore and the rospy fake QTrobot.
#include "../audio/audio_helpers.hpp"
#include "qtrobot_session.hpp"

#include <catch2/catch.hpp>

using namespace ros_test;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;

namespace {

const std::string kVitaVoice = "robots/speak/qtrobot-vita-voice.toml";

// Records the session's lines (tree/say), the TTS's timings (each line's audio length) and
// what the robot reported (robot/events, robot/spoken) into rec.jsonl.
std::string recorder(const TempDir& dir, const std::string& timings = "voice/timings") {
  return "\n[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" +
         (dir.path() / "rec.jsonl").string() + "\" }\ninputs = { in = [{ from = \"tree/say\", queue = 64 }, " +
         (timings.empty() ? "" : "{ from = \"" + timings + "\", queue = 256, policy = \"block\" }, ") +
         "{ from = \"robot/events\", queue = 64 }, { from = \"robot/spoken\", queue = 64 }] }\n";
}

std::vector<json> recorded(const TempDir& dir, const std::string& source) {
  std::vector<json> out;
  for (const auto& r : json_lines(dir / "rec.jsonl"))
    if (r.value("source", "") == source) out.push_back(r["body"]);
  return out;
}

// Each utterance's audio length as the TTS made it: its last sentence's offset plus length.
std::map<std::string, double> audio_seconds(const std::vector<json>& timings) {
  std::map<std::string, double> out;
  for (const auto& t : timings) {
    const auto& d = t["data"];
    auto& s = out[d["utterance"].get<std::string>()];
    s = std::max(s, d["offset_s"].get<double>() + d["seconds"].get<double>());
  }
  return out;
}

std::string set(const std::string& kv) { return " --set " + shell_quote(kv); }

struct Run {
  int status = -1;
  std::string out;
};

Run run_session(const TempDir& dir, const std::vector<std::string>& fake_options, const std::string& sets,
                const std::string& speak = kVitaVoice, const std::string& timings = "voice/timings") {
  const int port = free_port();
  auto core = start_roscore(port, dir.path());
  auto fake = start_fake(VITA_SOURCE_DIR, dir.path(), fake_options);
  const auto pipeline = write_pipeline(dir, speak, recorder(dir, timings));
  const auto r = vita::test::run_command("timeout -s KILL 300 " + vita_run_command(dir, sets, pipeline));
  return {r.status, r.out};
}

std::vector<json> phase(const std::vector<json>& calls, const std::string& p) { return with(calls, "phase", p); }

// What PocketSphinx hears in `wav` (behind detector.vad, as the coachee's speech is heard),
// the file padded with silence and a faint noise floor as a room would have it.
std::string transcribe(const TempDir& dir, const fs::path& wav) {
  const auto sound = vita::audio::read_sound_file(wav);
  REQUIRE(sound.channels == 1);
  std::vector<float> x = audio_test::silence(sound.rate, 0.5);
  audio_test::append(x, sound.samples);
  audio_test::append(x, audio_test::silence(sound.rate, 1.5));
  audio_test::mix(x, audio_test::noise(sound.rate, static_cast<double>(x.size()) / sound.rate, -60.0, 5));
  const auto name = wav.stem().string();
  const auto padded = audio_test::write_wav(dir / (name + "-padded.wav"), sound.rate, x);
  const auto out = dir / (name + "-heard.jsonl");
  const auto r = audio_test::vita_run(
      dir.write(name + ".toml", audio_test::recogniser_pipeline(padded, out, "plugin = \"detector.stt_pocketsphinx\"",
                                                                "wait_for_transcript_ms = 60000", true)));
  INFO(r.out);
  REQUIRE(r.status == 0);
  std::string heard;
  for (const auto& t : audio_test::with_label(audio_test::read_records(out), "end_of_turn"))
    heard += (heard.empty() ? "" : " ") + t["body"]["data"].value("text", "");
  return heard;
}

}  // namespace

TEST_CASE("qtrobot voice=vita: each line is its emotion, its gesture, then audio/play of a WAV of the line's speech",
          "[ros][qtrobot][vita_voice]") {
  TempDir dir;
  const fs::path audio = dir / "audio";
  const auto r = run_session(dir, {"--audio-time-scale", "0.2"}, set("robot.audio_dir=\"" + audio.string() + "\""));
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto session = only_session(dir);
  CHECK(vita::test::read_json(session / "session.json")["end_reason"] == "completed");
  CHECK(status_labels(session).empty());

  const auto log = json_lines(dir / "fake.jsonl");
  // The robot's own voice says nothing.
  CHECK(with(log, "call", "talkText").empty());
  CHECK(with(log, "call", "say").empty());
  const auto calls = with(log, "call", "audio_play");
  const auto started = phase(calls, "start"), done = phase(calls, "done");
  CHECK(phase(calls, "refused").empty());

  const auto lines = recorded(dir, "tree/say");
  const auto seconds = audio_seconds(recorded(dir, "voice/timings"));
  REQUIRE(lines.size() >= 6);
  REQUIRE(started.size() == lines.size());  // every line of the session has words
  REQUIRE(done.size() == lines.size());
  const auto emotions = speak_file_table("emotions", "qtrobot-vita-voice.toml");
  const auto gestures = speak_file_table("gestures", "qtrobot-vita-voice.toml");
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string text = lines[i]["text"];
    INFO("line " << i + 1 << ": " << text << "; its call: " << started[i].dump());
    // The WAV is in audio_dir, as the robot is told, and holds this line's audio: as long as
    // the TTS made it for line i (flite's ids count lines from 1), and not silence.
    CHECK(started[i]["filepath"] == audio.string());
    CHECK(fs::exists(audio / started[i]["filename"].get<std::string>()));  // kept: keep_audio's default
    CHECK(started[i]["rate"] == 16000);
    CHECK(started[i]["channels"] == 1);
    const std::string id = "tts-" + std::to_string(i + 1);
    REQUIRE(seconds.count(id));
    CHECK(std::abs(started[i]["duration"].get<double>() - seconds.at(id)) < 0.05);
    CHECK(started[i]["rms"].get<double>() > 0.01);
    // One call at a time, each after the previous one has answered, and the line's emotion
    // and gesture in between.
    const double after = i == 0 ? 0.0 : done[i - 1]["t"].get<double>();
    CHECK(started[i]["t"].get<double>() >= after);
    const double before = done[i]["t"];
    const auto arrived = [&](const std::string& topic, const std::string& data) {
      for (const auto& e : with(log, "topic", topic))
        if (e["data"] == data && e["t"].get<double>() >= after && e["t"].get<double>() <= before) return true;
      return false;
    };
    CHECK(arrived("emotion", emotions.at(lines[i]["emotion"])));
    CHECK(arrived("gesture", gestures.at(lines[i]["gesture"])));
  }
  // robot/events brackets each call and robot/spoken follows it: one of each per line.
  const auto events = recorded(dir, "robot/events");
  const auto spoken = recorded(dir, "robot/spoken");
  REQUIRE(spoken.size() == lines.size());
  REQUIRE(events.size() == 2 * lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    CHECK(events[2 * i]["label"] == "playback_start");
    CHECK(events[2 * i + 1]["label"] == "playback_end");
    CHECK(spoken[i]["data"]["text"] == lines[i]["text"]);
    CHECK_FALSE(spoken[i]["data"].contains("error"));
  }
  // Only the finished WAVs are left: no temporary file.
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(audio)) {
    INFO(e.path().string());
    CHECK(e.path().extension() == ".wav");
    CHECK(e.path().filename().string().front() != '.');
    ++files;
  }
  CHECK(files == lines.size());

  // What the robot was asked to play is the line's speech: PocketSphinx hears each file as
  // its own line's words, nearer to them than to any other line's.
  std::size_t errors = 0, words = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string heard = transcribe(dir, audio / started[i]["filename"].get<std::string>());
    const auto h = audio_test::normalised_words(heard);
    const auto distance = [&](std::size_t j) {
      const auto reference = audio_test::normalised_words(lines[j]["text"].get<std::string>());
      return static_cast<double>(audio_test::word_errors(reference, h)) / static_cast<double>(reference.size());
    };
    INFO("line " << i + 1 << ": \"" << lines[i]["text"].get<std::string>() << "\" heard as \"" << heard << "\"");
    for (std::size_t j = 0; j < lines.size(); ++j)
      if (j != i && lines[j]["text"] != lines[i]["text"]) CHECK(distance(i) < distance(j));
    const auto reference = audio_test::normalised_words(lines[i]["text"].get<std::string>());
    errors += audio_test::word_errors(reference, h);
    words += reference.size();
  }
  const double wer = static_cast<double>(errors) / static_cast<double>(words);
  std::cout << "  qtrobot vita voice: word error rate of the played files " << wer << " (" << errors << " of " << words
            << " words)\n";
  CHECK(wer <= 0.4);
}

TEST_CASE("qtrobot voice=vita: an audio/play that answers status false: the robot's own voice says the line",
          "[ros][qtrobot][vita_voice]") {
  TempDir dir;
  const fs::path audio = dir / "audio";
  const auto r = run_session(dir, {"--audio-play", "refuse", "--ms-per-char", "1"},
                             set("robot.audio_dir=\"" + audio.string() + "\"") + set("robot.keep_audio=false"));
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto session = only_session(dir);
  CHECK(vita::test::read_json(session / "session.json")["end_reason"] == "completed");
  CHECK_THAT(r.out, Contains("/qt_robot/audio/play") && Contains("status false"));

  const auto log = json_lines(dir / "fake.jsonl");
  const auto lines = recorded(dir, "tree/say");
  REQUIRE(lines.size() >= 6);
  const auto refused = phase(with(log, "call", "audio_play"), "refused");
  const auto talks = phase(with(log, "call", "talkText"), "done");
  REQUIRE(refused.size() == lines.size());
  REQUIRE(talks.size() == lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    CHECK(talks[i]["message"] == lines[i]["text"]);
    CHECK(refused[i]["t"].get<double>() <= talks[i]["t"].get<double>());
  }
  const auto labels = status_labels(session);
  CHECK(static_cast<std::size_t>(std::count(labels.begin(), labels.end(), "audio_play_failed")) == lines.size());
  for (const auto& s : recorded(dir, "robot/spoken")) CHECK_FALSE(s["data"].contains("error"));
  // keep_audio = false: each file went when its call had answered.
  CHECK(fs::is_empty(audio));
}

TEST_CASE(
    "qtrobot voice=vita: an audio/play that never answers fails the line after audio_wait_s with on_audio_failure "
    "= error",
    "[ros][qtrobot][vita_voice]") {
  TempDir dir;
  // Two PCs: VITA writes into audio_dir, the robot reads the same folder at another path.
  const fs::path audio = dir / "audio", robot_view = dir / "robot-view";
  fs::create_directories(audio);
  fs::create_directory_symlink(audio, robot_view);
  const auto r = run_session(dir, {"--audio-play", "hang"},
                             set("robot.audio_dir=\"" + audio.string() + "\"") +
                                 set("robot.robot_audio_dir=\"" + robot_view.string() + "\"") +
                                 set("robot.audio_wait_s=1") + set("robot.on_audio_failure=error"));
  INFO(r.out);
  CHECK(r.status == 3);  // the session ended as robot_failed
  const auto meta = vita::test::read_json(only_session(dir) / "session.json");
  CHECK(meta["end_reason"] == "robot_failed");
  CHECK_THAT(meta.value("end_detail", ""), Contains("/qt_robot/audio/play") && Contains("audio_wait_s"));
  // The first line was tried once, and the robot's voice said nothing.
  const auto log = json_lines(dir / "fake.jsonl");
  const auto started = phase(with(log, "call", "audio_play"), "start");
  REQUIRE(started.size() == 1);
  CHECK(started[0]["filepath"] == robot_view.string());
  CHECK(with(log, "call", "talkText").empty());
  const auto spoken = recorded(dir, "robot/spoken");
  REQUIRE(spoken.size() == 1);
  CHECK_THAT(spoken[0]["data"].value("error", ""), Contains("did not answer"));
}

TEST_CASE(
    "qtrobot voice=vita with no audio coming from a TTS: each line is said with the robot's voice after "
    "audio_wait_s",
    "[ros][qtrobot][vita_voice]") {
  TempDir dir;
  // A speak half whose robot has no TTS wired to `audio`: a lab's wiring mistake.
  const auto speak = dir.write("speak.toml",
                               "[[node]]\nid = \"robot\"\nplugin = \"actuator.qtrobot\"\n"
                               "inputs = { utterance = \"tree/say\" }\n"
                               "params = { voice = \"vita\", audio_wait_s = 0.5, audio_dir = \"" +
                                   (dir / "audio").string() +
                                   "\" }\n\n[wire.session]\nlog = { from = \"robot/status\", queue = 64 }\n");
  const auto r = run_session(dir, {"--ms-per-char", "1"}, "", speak.string(), "");
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto session = only_session(dir);
  CHECK(vita::test::read_json(session / "session.json")["end_reason"] == "completed");
  CHECK_THAT(r.out, Contains("no audio of the line came from the TTS"));
  const auto lines = recorded(dir, "tree/say");
  REQUIRE(lines.size() >= 6);
  const auto log = json_lines(dir / "fake.jsonl");
  CHECK(with(log, "call", "audio_play").empty());
  const auto talks = phase(with(log, "call", "talkText"), "done");
  REQUIRE(talks.size() == lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) CHECK(talks[i]["message"] == lines[i]["text"]);
  const auto labels = status_labels(session);
  CHECK(static_cast<std::size_t>(std::count(labels.begin(), labels.end(), "no_audio")) == lines.size());
}

TEST_CASE("qtrobot with the robot PC's sound card: the speaker says the lines, the robot shows their faces and arms",
          "[ros][qtrobot][vita_voice]") {
  TempDir dir;
  const fs::path wavs = dir / "played";
  const auto r = run_session(dir, {}, set("robot.device=\"\"") + set("robot.directory=\"" + wavs.string() + "\""),
                             "robots/speak/qtrobot-speaker.toml");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(vita::test::read_json(only_session(dir) / "session.json")["end_reason"] == "completed");
  const auto log = json_lines(dir / "fake.jsonl");
  // No line goes to the robot's voice or its audio player; every line's emotion reaches it.
  CHECK(with(log, "call", "talkText").empty());
  CHECK(with(log, "call", "audio_play").empty());
  const auto lines = recorded(dir, "tree/say");
  REQUIRE(lines.size() >= 6);
  const auto emotions = speak_file_table("emotions", "qtrobot-speaker.toml");
  const auto shown = with(log, "topic", "emotion");
  REQUIRE(shown.size() == lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) CHECK(shown[i]["data"] == emotions.at(lines[i]["emotion"]));
  // Node `robot` (the speaker) reports each line once, with its file.
  const auto spoken = recorded(dir, "robot/spoken");
  REQUIRE(spoken.size() == lines.size());
  for (std::size_t i = 0; i < lines.size(); ++i) {
    CHECK(spoken[i]["data"]["text"] == lines[i]["text"]);
    CHECK(fs::exists(spoken[i]["data"]["file"].get<std::string>()));
  }
}
