// configs/pipelines/voice-demo.toml: a whole spoken session, headless. The robot speaks with
// flite into WAV files, a simulated coachee answers aloud into a simulated room, and the
// session's end of turn and durations come from that audio.
#include "audio_helpers.hpp"

#include <toml++/toml.h>

#include <algorithm>

using audio_test::json;
using audio_test::TempDir;
namespace fs = std::filesystem;

namespace {

std::vector<fs::path> files_in(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST_CASE("the voice demo runs a whole spoken session of 8 turns with durations from the audio",
          "[audio][session][flite]") {
  TempDir dir;
  const fs::path pipeline = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines" / "voice-demo.toml";
  auto set = [](const std::string& key, const fs::path& value) {
    return " --set " + vita::test::shell_quote(key + "=\"" + value.string() + "\"");
  };
  // The paper's study, keeping the per-second voice features with the session.
  std::ifstream default_study(fs::path(VITA_SOURCE_DIR) / "configs" / "studies" / "default.toml");
  std::string study((std::istreambuf_iterator<char>(default_study)), std::istreambuf_iterator<char>());
  const auto flag = study.find("record_features = false");
  REQUIRE(flag != std::string::npos);
  study.replace(flag, std::string("record_features = false").size(), "record_features = true");
  const fs::path study_file = dir.write("study.toml", study);
  // The room's clock runs 4x faster than the wall clock: the same audio, a quarter of the wait.
  const auto r =
      audio_test::vita_run(pipeline, "--coachee V01 --week 1" + set("session.records", dir / "records") +
                                         set("session.study", study_file) + set("robot.directory", dir / "robot") +
                                         set("coachee_recording.directory", dir / "coachee") + " --set mic.speedup=4");
  INFO(r.out);
  REQUIRE(r.status == 0);

  const auto sessions = files_in(dir / "records" / "V01");
  REQUIRE(sessions.size() == 1);
  std::ifstream meta_in(sessions[0] / "session.json");
  const json meta = json::parse(meta_in);
  CHECK(meta["end_reason"] == "completed");
  std::vector<json> turns;
  std::ifstream in(sessions[0] / "turns.jsonl");
  for (std::string line; std::getline(in, line);) turns.push_back(json::parse(line));
  REQUIRE(turns.size() == 8);

  // Each answer the coachee spoke is one WAV in the room's recording and one turn.
  const auto answers = files_in(dir / "coachee");
  REQUIRE(answers.size() == 8);
  // The coachee's script (answers.lines in voice-demo.toml); the session gets what the
  // recogniser heard of it.
  const std::vector<std::string> script = {
      "I went for a long walk by the river with my sister on Sunday.",
      "It was sunny, and we talked for hours about our childhood.",
      "I felt calm and really happy.",
      "My colleague brought me coffee on Monday.",
      "We laughed a lot at lunch.",
      "I finished a painting I had started months ago.",
      "I am proud of it.",
      "Thank you, this was nice.",
  };
  std::size_t errors = 0, words = 0;
  for (std::size_t i = 0; i < turns.size(); ++i) {
    INFO("turn " << i << ": " << turns[i].dump());
    const json& t = turns[i];
    CHECK(t["measured"] == "audio");
    // The recogniser's form (lower case, no punctuation), not the script's.
    const std::string heard = t["coachee_text"].get<std::string>();
    CHECK(heard.find_first_of("ABCDEFGHIJKLMNOPQRSTUVWXYZ.,") == std::string::npos);
    const auto reference = audio_test::normalised_words(script[i]);
    errors += audio_test::word_errors(reference, audio_test::normalised_words(heard));
    words += reference.size();
    const auto said = vita::audio::read_sound_file(answers[i]);
    const auto span = audio_test::loud_span(said.samples, said.rate);
    CHECK(t["speech_s"].get<double>() == Approx(span.end_s - span.start_s).epsilon(0.10));
    // The answer starts after the robot's line (after synthesis and flite's own lead-in; how
    // long that takes depends on the machine's load, so there is no upper bound).
    CHECK(t["silence_s"].get<double>() > 0.0);

    // The turn's speech features (detector.speech_features over the turn's span of the room's
    // audio): the span of the answer, mostly voiced, at the pitch of a male voice (flite's rms,
    // about 100-130 Hz: 22-27 semitones above 27.5 Hz), audible.
    REQUIRE(t.contains("speech_features"));
    const json& sf = t["speech_features"];
    REQUIRE(sf.is_object());
    const double span_s = sf["end_s"].get<double>() - sf["start_s"].get<double>();
    CHECK(span_s >= t["speech_s"].get<double>() - 1e-6);
    CHECK(sf["speech_s"].get<double>() == Approx(t["speech_s"].get<double>()).margin(1e-9));
    CHECK(sf["frames"].get<double>() == Approx(span_s * 100.0).margin(4.0));
    CHECK(sf["voiced_frames"].get<double>() > 0.3 * sf["frames"].get<double>());
    const json& f = sf["features"];
    CHECK(f["F0semitoneFrom27.5Hz_sma3nz_amean"].get<double>() > 18.0);
    CHECK(f["F0semitoneFrom27.5Hz_sma3nz_amean"].get<double>() < 30.0);
    CHECK(f["Loudness_sma3_amean"].get<double>() > 0.1);
    CHECK(f["duration_s"].get<double>() == Approx(span_s).margin(0.02));
  }
  CHECK(static_cast<double>(errors) / static_cast<double>(words) <= 0.25);
  // Every robot line is a WAV: greeting, introduction, explanation, first question, 7 replies, closing.
  CHECK(files_in(dir / "robot").size() == 12);

  // The per-second voice features of the whole session, one row per second of the room's
  // audio, under the session's clock (session_s) and the stream's (t_s).
  std::ifstream features(sessions[0] / "features-audio.csv");
  std::string header;
  REQUIRE(std::getline(features, header));
  CHECK(header.rfind("session_s,t_s,", 0) == 0);
  CHECK_THAT(header, Catch::Contains(",Loudness_sma3,") && Catch::Contains(",F0semitoneFrom27.5Hz_sma3nz,"));
  std::vector<double> stream_s, session_s;
  for (std::string row; std::getline(features, row);) {
    const auto comma = row.find(',');
    session_s.push_back(std::stod(row.substr(0, comma)));
    stream_s.push_back(std::stod(row.substr(comma + 1)));
  }
  REQUIRE(stream_s.size() > 30);
  for (std::size_t i = 1; i < stream_s.size(); ++i) {
    CHECK(stream_s[i] > stream_s[i - 1]);
    CHECK(session_s[i] >= session_s[i - 1]);
  }
  CHECK(meta["features"]["audio"]["rows"] == stream_s.size());

  // The rupture detector ran on the voice (parts/rupture.toml, with the shipped synthetic model,
  // which it says); each rupture it found is one of the session's, in events.jsonl with the
  // inputs it had.
  CHECK_THAT(r.out, Catch::Contains("SYNTHETIC"));
  int ruptures = 0, windows = 0;
  std::ifstream events(sessions[0] / "events.jsonl");
  for (std::string line; std::getline(events, line);) {
    const json e = json::parse(line);
    if (e["source"] == "rupture/probability") ++windows;
    if (e["source"] != "rupture/rupture" && e["source"] != "rupture/probability") continue;
    ruptures += e["source"] == "rupture/rupture" ? 1 : 0;
    CHECK(e["body"]["data"]["inputs"] == "audio");
  }
  // One probability per 7 s of the room's audio (its per-second rows), but for the last window.
  CHECK(windows >= static_cast<int>(stream_s.size() - 10) / 7);
  CHECK(meta["ruptures"] == ruptures);
}

TEST_CASE("voice.toml, the adaptive session by voice on a laptop, is a valid pipeline of the real audio plugins",
          "[audio][session]") {
  const fs::path pipeline = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines" / "voice.toml";
  const std::string vita =
      "env VITA_PLUGIN_PATH=" + vita::test::shell_quote(VITA_PLUGIN_DIR) + " " + vita::test::shell_quote(VITA_EXE);
  const auto valid = vita::test::run_command(vita + " validate " + vita::test::shell_quote(pipeline.string()));
  INFO(valid.out);
  REQUIRE(valid.status == 0);
  // Microphone -> echo canceller -> VAD and recogniser, the recogniser's words to the VAD, its
  // turns to the session tree; flite -> the sound card, whose `spoken` the VAD counts silence
  // from, and whose played signal the canceller removes from the microphone.
  const auto graph = vita::test::run_command(vita + " graph " + vita::test::shell_quote(pipeline.string()));
  REQUIRE(graph.status == 0);
  for (const std::string edge :
       {"\"mic_raw\":\"o_audio\" -> \"mic\":\"i_audio\"", "\"mic\":\"o_audio\" -> \"stt\":\"i_audio\"",
        "\"mic\":\"o_audio\" -> \"coachee\":\"i_audio\"", "\"coachee\":\"o_events\" -> \"stt\":\"i_vad\"",
        "\"stt\":\"o_text\" -> \"coachee\":\"i_text\"", "\"robot\":\"o_spoken\" -> \"coachee\":\"i_spoken\"",
        "\"voice\":\"o_audio\" -> \"robot\":\"i_audio\"", "\"coachee\":\"o_end_of_turn\" -> \"tree\"",
        "sensor.microphone", "utility.echo_canceller", "policy.dqn",
        // The echo canceller (configs/robots/listen/parts/echo-canceller.toml): what the speaker
        // plays and when, into the canceller; the echo it leaves, into the VAD's level gate; the
        // VAD's barge-in stops the speaker.
        "\"robot\":\"o_played\" -> \"mic\":\"i_reference\"", "\"mic\":\"o_reference\" -> \"coachee\":\"i_reference\"",
        "\"robot\":\"o_events\" -> \"coachee\":\"i_playback\"",
        "\"coachee\":\"o_barge_in\" -> \"robot\":\"i_control\""}) {
    INFO(edge);
    CHECK(graph.out.find(edge) != std::string::npos);
  }
}

TEST_CASE("the voice demo with every window a rupture forces a repair and says the repair line",
          "[audio][session][flite][rupture]") {
  // detector.rupture at threshold 0 reports each 10 s window of the coachee's voice as a
  // rupture; past the study's rupture_threshold (0 here: the demo's answers fill a few windows
  // only) the session forces the next action to be a repair, and the tree says one of the
  // exercise's repair lines.
  TempDir dir;
  std::ifstream default_study(fs::path(VITA_SOURCE_DIR) / "configs" / "studies" / "default.toml");
  std::string study((std::istreambuf_iterator<char>(default_study)), std::istreambuf_iterator<char>());
  const auto at = study.find("rupture_threshold = 3");
  REQUIRE(at != std::string::npos);
  study.replace(at, std::string("rupture_threshold = 3").size(), "rupture_threshold = 0");
  const fs::path study_file = dir.write("study.toml", study);
  const fs::path pipeline = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines" / "voice-demo.toml";
  const auto r = audio_test::vita_run(
      pipeline, "--coachee V02 --week 1 --set " +
                    vita::test::shell_quote("session.records=\"" + (dir / "records").string() + "\"") + " --set " +
                    vita::test::shell_quote("robot.directory=\"" + (dir / "robot").string() + "\"") + " --set " +
                    vita::test::shell_quote("coachee_recording.directory=\"" + (dir / "coachee").string() + "\"") +
                    " --set " + vita::test::shell_quote("session.study=\"" + study_file.string() + "\"") +
                    " --set mic.speedup=4 --set rupture.threshold=0.0");
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto sessions = files_in(dir / "records" / "V02");
  REQUIRE(sessions.size() == 1);
  const json meta = json::parse(std::ifstream(sessions[0] / "session.json"));
  CHECK(meta["end_reason"] == "completed");
  CHECK(meta["ruptures"].get<int>() > 0);

  const toml::table exercise =
      toml::parse_file((fs::path(VITA_SOURCE_DIR) / "configs/exercises/savouring.toml").string());
  std::vector<std::string> repairs;
  for (const auto& line : *exercise["repair"].as_array()) repairs.push_back(line.value<std::string>().value());
  int said = 0;
  std::ifstream in(sessions[0] / "turns.jsonl");
  for (std::string line; std::getline(in, line);) {
    const json t = json::parse(line);
    if (!t.contains("action") || t["action"].value("action", "") != "repair") continue;
    INFO(t.dump());
    CHECK(std::find(repairs.begin(), repairs.end(), t["line"]["text"].get<std::string>()) != repairs.end());
    ++said;
  }
  CHECK(said >= 1);
}
