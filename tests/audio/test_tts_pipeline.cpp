// actuator.tts_flite in a real pipeline: a tree says coaching lines, the TTS speaks them into
// actuator.speaker (one WAV per line) and detector.vad, and the phoneme timings it publishes
// agree with the audio and with what the VAD hears.
#include "audio_helpers.hpp"

using audio_test::json;
using audio_test::read_records;
using audio_test::TempDir;
using audio_test::with_label;
namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kLines = {
    "Hello! It is good to see you again.",
    "What went well for you this week?",
    "That sounds like a lovely walk. How did you feel afterwards?",
};

std::string tts_pipeline(const fs::path& dir, const std::string& voice) {
  std::string tree = "[tree]\nroot = \"lines\"\n\n[tree.nodes.lines]\ntype = \"Sequence\"\nchildren = [";
  for (std::size_t i = 0; i < kLines.size(); ++i) {
    tree += "\n  { type = \"Publish\", topic = \"say\", message = \"utterance\", body = { text = \"" + kLines[i] +
            "\" } },\n  { type = \"WaitMessage\", topic = \"speaker/spoken\", since = \"start\", timeout_ms = 60000 },";
  }
  tree += "\n]\n";
  return audio_test::pipeline_header("tts") + "tick_hz = 50\n\n" +  // (inside [pipeline])
         "[[node]]\nid = \"tts\"\nplugin = \"actuator.tts_flite\"\nparams = { voice = \"" + voice +
         "\" }\ninputs = { utterance = \"tree/say\" }\n\n"
         // idle_ms = 1: a marked line must still wait for its end mark, however long the next
         // sentence takes to synthesise (one file per line, checked below).
         "[[node]]\nid = \"speaker\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" +
         (dir / "spoken").string() +
         "\", idle_ms = 1 }\ninputs = { audio = { from = \"tts/audio\", queue = 64, policy = \"block\" } }\n\n"
         "[[node]]\nid = \"vad\"\nplugin = \"detector.vad\"\nparams = { end_of_turn_silence_ms = 0 }\n"
         "inputs = { audio = { from = \"tts/audio\", queue = 64, policy = \"block\" } }\n\n"
         "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" +
         (dir / "rec.jsonl").string() +
         "\" }\ninputs = { in = [{ from = \"tts/timings\", queue = 64, policy = \"block\" }, "
         "{ from = \"vad/events\", queue = 64, policy = \"block\" }, \"speaker/spoken\"] }\n\n" +
         tree;
}

// Speech in the timings: every phone that is not a pause, and the pauses shorter than the
// VAD's hang-over that lie between phones (those the VAD bridges).
double speech_in(const json& phonemes, double bridged_s) {
  double speech = 0;
  for (std::size_t i = 0; i < phonemes.size(); ++i) {
    const double d = phonemes[i]["end_s"].get<double>() - phonemes[i]["start_s"].get<double>();
    const bool pause = phonemes[i]["phone"] == "pau";
    const bool inside = i > 0 && i + 1 < phonemes.size();
    if (!pause || (inside && d < bridged_s)) speech += d;
  }
  return speech;
}

}  // namespace

TEST_CASE("tts_flite speaks each line into one WAV, with timings that match the audio and the VAD",
          "[audio][tts][flite]") {
  for (const std::string voice : {"slt", "rms"}) {
    INFO("voice " << voice);
    TempDir dir;
    const auto r = audio_test::vita_run(dir.write("p.toml", tts_pipeline(dir.path(), voice)));
    INFO(r.out);
    REQUIRE(r.status == 0);
    const auto records = read_records(dir / "rec.jsonl");

    // One WAV per line, as long as the timings say.
    const auto timings = with_label(records, "phonemes");
    REQUIRE(with_label(records, "spoken").size() == kLines.size());
    CHECK(std::distance(fs::directory_iterator(dir / "spoken"), fs::directory_iterator()) ==
          static_cast<std::ptrdiff_t>(kLines.size()));
    double truth_speech = 0;
    for (std::size_t line = 0; line < kLines.size(); ++line) {
      INFO("line " << line);
      const std::string number = std::to_string(line + 1);
      const auto wav = vita::audio::read_sound_file(
          dir / "spoken" / ("utterance-" + std::string(4 - number.size(), '0') + number + ".wav"));
      CHECK(wav.rate == 16000);
      const std::string id = "tts-" + std::to_string(line + 1);
      double seconds = 0;
      int sentences = 0;
      for (const auto& t : timings) {
        const json& d = t["body"]["data"];
        if (d["utterance"] != id) continue;
        // Sentences follow each other. `seconds` is announced before the audio (flite streams
        // it), from the wave flite sized for the sentence, whose last frame (5 ms at 16 kHz,
        // 10 ms for kal) it may trim at the end: at most one such frame per sentence.
        CHECK(d["offset_s"].get<double>() == Approx(seconds).margin(0.0101 * sentences + 1e-9));
        seconds += d["seconds"].get<double>();
        ++sentences;
        // Phones tile the sentence from its start to (about) its end; visemes too.
        const json& ph = d["phonemes"];
        REQUIRE(ph.size() > 3);
        CHECK(ph.front()["start_s"].get<double>() == Approx(d["offset_s"].get<double>()));
        for (std::size_t i = 1; i < ph.size(); ++i) CHECK(ph[i]["start_s"] == ph[i - 1]["end_s"]);
        CHECK(ph.back()["end_s"].get<double>() ==
              Approx(d["offset_s"].get<double>() + d["seconds"].get<double>()).margin(0.05));
        const json& vis = d["visemes"];
        REQUIRE(vis.size() > 2);
        CHECK(vis.front()["viseme"] == "sil");
        CHECK(vis.back()["end_s"] == ph.back()["end_s"]);
        for (std::size_t i = 1; i < vis.size(); ++i) CHECK(vis[i]["viseme"] != vis[i - 1]["viseme"]);
        truth_speech += speech_in(ph, 0.3);
      }
      // "Hello! It is good to see you again." is two sentences, synthesised one after the other.
      CHECK(sentences == (line == 1 ? 1 : 2));
      CHECK(static_cast<double>(wav.frames()) / wav.rate == Approx(seconds).margin(0.0101 * sentences + 1e-6));
    }

    // The VAD hears as much speech as was synthesised, within 10%.
    double vad_speech = 0;
    for (const auto& e : with_label(records, "speech_end")) vad_speech += e["body"]["data"]["duration_s"].get<double>();
    CHECK(vad_speech == Approx(truth_speech).epsilon(0.10));
  }
}

TEST_CASE("vita say writes a line spoken by flite to a WAV file", "[audio][tts][cli]") {
  TempDir dir;
  const auto out = dir / "hello.wav";
  const auto r = vita::test::run_command("env VITA_PLUGIN_PATH= " + vita::test::shell_quote(VITA_EXE) +
                                         " say 'Hello there. How was your week?' --voice rms --out " +
                                         vita::test::shell_quote(out.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto wav = vita::audio::read_sound_file(out);
  CHECK(wav.rate == 16000);
  CHECK(wav.channels == 1);
  const double seconds = static_cast<double>(wav.frames()) / wav.rate;
  CHECK(seconds > 1.0);
  CHECK(seconds < 5.0);
  const auto span = audio_test::loud_span(wav.samples, wav.rate);
  CHECK(span.end_s - span.start_s > 0.8);  // speech, not silence

  const auto rate = vita::test::run_command("env VITA_PLUGIN_PATH= " + vita::test::shell_quote(VITA_EXE) +
                                            " say 'Hello.' --rate 48000 --out " +
                                            vita::test::shell_quote((dir / "48k.wav").string()));
  INFO(rate.out);
  REQUIRE(rate.status == 0);
  CHECK(vita::audio::read_sound_file(dir / "48k.wav").rate == 48000);

  const auto bad_voice = vita::test::run_command("env VITA_PLUGIN_PATH= " + vita::test::shell_quote(VITA_EXE) +
                                                 " say 'Hello.' --voice nobody --out " +
                                                 vita::test::shell_quote((dir / "x.wav").string()));
  INFO(bad_voice.out);
  CHECK(bad_voice.status == 1);
  CHECK_THAT(bad_voice.out, Catch::Contains("voice") && Catch::Contains("nobody"));
  CHECK_FALSE(fs::exists(dir / "x.wav"));

  const auto no_out = vita::test::run_command(vita::test::shell_quote(VITA_EXE) + " say 'Hello.'");
  CHECK(no_out.status == 2);
  CHECK_THAT(no_out.out, Catch::Contains("--out"));
  const auto help = vita::test::run_command(vita::test::shell_quote(VITA_EXE) + " say --help");
  CHECK(help.status == 0);
  CHECK_THAT(help.out, Catch::Contains("vita say TEXT") && Catch::Contains("Exit codes"));
}
