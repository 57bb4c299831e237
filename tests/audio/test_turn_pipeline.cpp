// detector.vad in a real pipeline on recordings of spoken answers (flite's voices, made at
// test time): one end_of_turn per answer, with the data the session expects
// (docs/session-protocol.md), and pauses inside an answer never ending the turn early.
#include "audio_helpers.hpp"

using audio_test::json;
using audio_test::read_records;
using audio_test::TempDir;
using audio_test::with_label;
namespace fs = std::filesystem;

namespace {

// Three answers of two sentences each; inside an answer a pause of `pause_s` between the
// sentences' speech, between answers `gap_s`, all over faint room noise.
struct Recording {
  fs::path file;
  std::vector<double> speech_s;  // per answer: the sentences' speech spans, summed
  std::vector<double> onset_s;   // per answer: where its speech begins
  int rate = 0;
};

Recording make_answers(const TempDir& dir, const std::string& voice, double pause_s, double gap_s) {
  const std::vector<std::vector<std::string>> answers = {
      {"I went for a long walk by the river with my sister.", "It was sunny and we talked for hours."},
      {"My colleague brought me coffee on Monday.", "We laughed a lot at lunch."},
      {"I finished a painting I had started months ago.", "I am really proud of it."},
  };
  Recording rec;
  std::vector<float> x;
  for (const auto& answer : answers) {
    double speech = 0;
    bool first = true;
    for (const auto& sentence : answer) {
      const auto said = audio_test::flite_say(dir / "s.wav", sentence, voice);
      rec.rate = said.rate;
      // flite's own silence before and after the sentence is cut, so that the pause between
      // the sentences' speech is exactly `pause_s`.
      const auto span = audio_test::loud_span(said.samples, said.rate);
      const auto from = static_cast<std::ptrdiff_t>(span.start_s * said.rate);
      const auto to = static_cast<std::ptrdiff_t>(span.end_s * said.rate);
      audio_test::append(x, audio_test::silence(said.rate, first ? gap_s : pause_s));
      if (first) rec.onset_s.push_back(static_cast<double>(x.size()) / said.rate);
      speech += span.end_s - span.start_s;
      audio_test::append(x, std::vector<float>(said.samples.begin() + from, said.samples.begin() + to));
      first = false;
    }
    rec.speech_s.push_back(speech);
  }
  audio_test::append(x, audio_test::silence(rec.rate, gap_s));
  audio_test::mix(x, audio_test::noise(rec.rate, static_cast<double>(x.size()) / rec.rate, -60.0, 21));
  rec.file = audio_test::write_wav(dir / ("answers-" + voice + ".wav"), rec.rate, x);
  return rec;
}

// The recorder merges two ports, whose relative order is not kept; within one port it is.
json last_on_end_of_turn(const std::vector<json>& records) {
  json last;
  for (const auto& r : records)
    if (r["source"] == "coachee/end_of_turn") last = r;
  return last;
}

std::string pipeline(const fs::path& wav, const fs::path& out, const std::string& player_params,
                     const std::string& vad_params = "") {
  return audio_test::pipeline_header("turns") +
         "[[node]]\nid = \"mic\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" + wav.string() + "\", " +
         player_params + " }\n\n[[node]]\nid = \"coachee\"\nplugin = \"detector.vad\"\nparams = { " + vad_params +
         " }\ninputs = { audio = { from = \"mic/audio\", queue = 16, policy = \"block\" } }\n\n"
         "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" +
         out.string() +
         "\" }\ninputs = { in = [{ from = \"coachee/end_of_turn\", policy = \"block\" }, "
         "{ from = \"coachee/events\", queue = 64, policy = \"block\" }] }\n";
}

void check_turns(const Recording& rec, const std::vector<json>& records) {
  const auto turns = with_label(records, "end_of_turn");
  REQUIRE(turns.size() == 3);  // exactly one per answer
  for (std::size_t i = 0; i < turns.size(); ++i) {
    INFO("answer " << i);
    const json& d = turns[i]["body"]["data"];
    CHECK(d["measured"] == "audio");
    CHECK(d["text"] == "");  // no recogniser in this pipeline
    // Speech measured from the audio within 10% of the synthesised speech.
    CHECK(d["speech_s"].get<double>() == Approx(rec.speech_s[i]).epsilon(0.10));
    CHECK(d["start_s"].get<double>() == Approx(rec.onset_s[i]).margin(0.1));
    CHECK(d["waited_s"].get<double>() >= 1.0);
    CHECK(d["waited_s"].get<double>() < 1.0 + 0.05);
    CHECK(d["at_end_of_audio"] == false);
    CHECK(d["segments"].get<int>() >= 2);  // the pause between the sentences was heard...
  }
  // ... and the silence before each answer is measured: the first from the start of the audio,
  // the later ones from the end of the turn before.
  CHECK(turns[0]["body"]["data"]["silence_s"].get<double>() == Approx(rec.onset_s[0]).margin(0.1));
  for (std::size_t i = 1; i < turns.size(); ++i) {
    const double expected = rec.onset_s[i] - turns[i - 1]["body"]["data"]["end_s"].get<double>() -
                            turns[i - 1]["body"]["data"]["waited_s"].get<double>();
    CHECK(turns[i]["body"]["data"]["silence_s"].get<double>() == Approx(expected).margin(0.05));
  }
  // The stream's end follows every answer.
  const auto end = with_label(records, "end_of_input");
  REQUIRE(end.size() == 1);
  CHECK(last_on_end_of_turn(records)["body"]["label"] == "end_of_input");
}

// Runs the pipeline over `wav` in a fresh file under `dir` and returns what the recorder kept.
std::vector<json> run_turns(const TempDir& dir, const fs::path& wav, const std::string& player_params,
                            const std::string& vad_params = "") {
  static int runs = 0;
  const std::string name = "run-" + std::to_string(++runs);
  const auto out = dir / (name + ".jsonl");
  const auto r = audio_test::vita_run(dir.write(name + ".toml", pipeline(wav, out, player_params, vad_params)));
  INFO(r.out);
  REQUIRE(r.status == 0);
  return read_records(out);
}

}  // namespace

TEST_CASE("end of turn fires exactly once per spoken answer with pauses shorter than the threshold",
          "[audio][turn][flite]") {
  TempDir dir;
  for (const std::string voice : {"slt", "rms", "kal"}) {
    INFO("voice " << voice);
    const auto rec = make_answers(dir, voice, 0.6, 2.5);
    check_turns(rec, run_turns(dir, rec.file, "realtime = false"));
  }
}

TEST_CASE("the turns are the same when the file is resampled on the way in", "[audio][turn][flite]") {
  TempDir dir;
  const auto rec = make_answers(dir, "slt", 0.6, 2.5);
  check_turns(rec, run_turns(dir, rec.file, "realtime = false, rate = 48000"));
}

TEST_CASE("a pause longer than the threshold splits an answer in two", "[audio][turn][flite]") {
  TempDir dir;
  const auto rec = make_answers(dir, "slt", 1.6, 2.5);
  CHECK(with_label(run_turns(dir, rec.file, "realtime = false"), "end_of_turn").size() == 6);
  // With a longer threshold the same recording is three answers again.
  const auto longer = run_turns(dir, rec.file, "realtime = false", "end_of_turn_silence_ms = 2000");
  CHECK(with_label(longer, "end_of_turn").size() == 3);
}

TEST_CASE("an answer cut off by the end of the audio still ends its turn, then end_of_input", "[audio][turn]") {
  TempDir dir;
  auto x = audio_test::noise(16000, 1.0, -60.0);
  auto tone = audio_test::sine(16000, 800.0, 1.0, 0.2);
  audio_test::append(x, tone);  // the file ends while the "answer" is still going on
  const auto wav = audio_test::write_wav(dir / "cut.wav", 16000, x);
  const auto records = run_turns(dir, wav, "realtime = false");
  const auto turns = with_label(records, "end_of_turn");
  REQUIRE(turns.size() == 1);
  CHECK(turns[0]["body"]["data"]["at_end_of_audio"] == true);
  CHECK(turns[0]["body"]["data"]["speech_s"].get<double>() == Approx(1.0).margin(0.03));
  CHECK(last_on_end_of_turn(records)["body"]["label"] == "end_of_input");
}
