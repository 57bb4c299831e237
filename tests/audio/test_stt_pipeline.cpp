// detector.stt_pocketsphinx in a real pipeline: coaching answers spoken with flite's rms voice
// (made at test time), played by sensor.audio_file into detector.vad and the recogniser. The
// transcripts are scored (word error rate) against what was said, the speech the VAD measured
// against the synthesised speech, and the end of turn waits for the words and applies the
// mid-sentence rule to what the recogniser heard.
#include "audio_helpers.hpp"

#include <iostream>
#include <map>

using audio_test::json;
using audio_test::read_records;
using audio_test::TempDir;
using audio_test::with_label;
namespace fs = std::filesystem;

namespace {

const fs::path kAnswers = fs::path(VITA_SOURCE_DIR) / "plugins/detector/stt_pocketsphinx/fixtures/coaching_answers.txt";

std::vector<std::string> coaching_answers() {
  std::vector<std::string> lines;
  std::ifstream in(kAnswers);
  for (std::string line; std::getline(in, line);)
    if (!line.empty() && line[0] != '#') lines.push_back(line);
  return lines;
}

// Answers, each one turn: flite's own leading and trailing silence cut, `gap_s` of silence
// between them, faint room noise over everything.
struct Recording {
  fs::path file;
  std::vector<std::string> said;
  std::vector<double> speech_s, onset_s;
};

// Each answer is a list of phrases with `pause_s` of silence between them.
Recording speak(const TempDir& dir, const std::string& name, const std::vector<std::vector<std::string>>& answers,
                double pause_s, double gap_s) {
  Recording rec;
  std::vector<float> x;
  int rate = 16000;
  for (const auto& answer : answers) {
    double speech = 0;
    std::string said;
    for (std::size_t k = 0; k < answer.size(); ++k) {
      const auto voice = audio_test::flite_say(dir / "phrase.wav", answer[k], "rms");
      rate = voice.rate;
      const auto span = audio_test::loud_span(voice.samples, voice.rate);
      const auto from = static_cast<std::ptrdiff_t>(span.start_s * voice.rate);
      const auto to = static_cast<std::ptrdiff_t>(span.end_s * voice.rate);
      audio_test::append(x, audio_test::silence(rate, k == 0 ? gap_s : pause_s));
      if (k == 0) rec.onset_s.push_back(static_cast<double>(x.size()) / rate);
      audio_test::append(x, std::vector<float>(voice.samples.begin() + from, voice.samples.begin() + to));
      speech += span.end_s - span.start_s;
      said += (said.empty() ? "" : " ") + answer[k];
    }
    rec.speech_s.push_back(speech);
    rec.said.push_back(said);
  }
  audio_test::append(x, audio_test::silence(rate, gap_s));
  audio_test::mix(x, audio_test::noise(rate, static_cast<double>(x.size()) / rate, -60.0, 5));
  rec.file = audio_test::write_wav(dir / (name + ".wav"), rate, x);
  return rec;
}

// The wait is wall-clock time for the recogniser to catch up with a file read at full speed;
// generous, because a busy test machine may decode slowly.
std::string pipeline(const fs::path& wav, const fs::path& out, bool recogniser_to_vad, bool vad_in_real_time) {
  return audio_test::recogniser_pipeline(wav, out, "plugin = \"detector.stt_pocketsphinx\"",
                                         recogniser_to_vad ? "wait_for_transcript_ms = 60000" : "", recogniser_to_vad,
                                         vad_in_real_time);
}

std::vector<json> run(const TempDir& dir, const Recording& rec, const std::string& name, bool recogniser_to_vad,
                      bool vad_in_real_time = false) {
  const auto out = dir / (name + ".jsonl");
  const auto r =
      audio_test::vita_run(dir.write(name + ".toml", pipeline(rec.file, out, recogniser_to_vad, vad_in_real_time)));
  INFO(r.out);
  REQUIRE(r.status == 0);
  return read_records(out);
}

std::vector<json> of_type(const std::vector<json>& records, const std::string& type) {
  std::vector<json> out;
  for (const auto& r : records)
    if (r["type"] == type) out.push_back(r);
  return out;
}

}  // namespace

TEST_CASE("coaching answers spoken with flite are transcribed with a word error rate of at most 0.25",
          "[audio][stt][flite]") {
  TempDir dir;
  const auto lines = coaching_answers();
  REQUIRE(lines.size() >= 20);
  std::vector<std::vector<std::string>> answers;
  for (const auto& l : lines) answers.push_back({l});
  const auto rec = speak(dir, "answers", answers, 0.0, 1.5);
  const auto records = run(dir, rec, "answers", true);

  const auto turns = with_label(records, "end_of_turn");
  REQUIRE(turns.size() == lines.size());  // one turn per answer, each with its words

  std::size_t errors = 0, reference_words = 0;
  double speech_said = 0, speech_measured = 0;
  for (std::size_t i = 0; i < turns.size(); ++i) {
    const json& d = turns[i]["body"]["data"];
    const auto reference = audio_test::normalised_words(rec.said[i]);
    const auto heard = audio_test::normalised_words(d["text"].get<std::string>());
    const std::size_t e = audio_test::word_errors(reference, heard);
    std::cout << "  stt rms " << i + 1 << ": " << e << "/" << reference.size() << "  \"" << d["text"].get<std::string>()
              << "\"\n";
    errors += e;
    reference_words += reference.size();
    INFO("answer " << i + 1 << ": \"" << rec.said[i] << "\" heard as \"" << d["text"].get<std::string>() << "\"");
    CHECK(d["measured"] == "audio");
    CHECK(d["at_end_of_audio"] == false);
    // The speech the VAD measured is the synthesised speech, within 10%.
    CHECK(d["speech_s"].get<double>() == Approx(rec.speech_s[i]).epsilon(0.10));
    CHECK(d["start_s"].get<double>() == Approx(rec.onset_s[i]).margin(0.1));
    speech_said += rec.speech_s[i];
    speech_measured += d["speech_s"].get<double>();
  }
  const double wer = static_cast<double>(errors) / static_cast<double>(reference_words);
  std::cout << "  stt rms: word error rate " << wer << " (" << errors << " of " << reference_words
            << " words), speech measured " << speech_measured << " s of " << speech_said << " s synthesised\n";
  CHECK(wer <= 0.25);
  CHECK(speech_measured == Approx(speech_said).epsilon(0.10));

  // One final per VAD segment, dated in stream time at the segment, with a confidence; partials
  // of the same segment before it.
  const auto texts = of_type(records, "text");
  std::vector<json> finals;
  std::map<std::int64_t, int> partials_by_start;
  for (const auto& t : texts) {
    if (t["body"]["final"].get<bool>()) {
      finals.push_back(t);
    } else {
      CHECK(partials_by_start.size() <= finals.size() + 1);  // partials of the segment being decoded only
      partials_by_start[t["body"]["start_ns"].get<std::int64_t>()] += 1;
      CHECK(t["body"]["confidence"].get<double>() == 0.0);
    }
  }
  REQUIRE(finals.size() == turns.size());
  int with_partials = 0;
  for (std::size_t i = 0; i < finals.size(); ++i) {
    const json& b = finals[i]["body"];
    const json& d = turns[i]["body"]["data"];
    INFO("final " << i + 1 << ": " << b.dump());
    CHECK(b["text"] == d["text"]);
    CHECK(b["lang"] == "en");
    CHECK(b["confidence"].get<double>() > 0.2);
    CHECK(b["confidence"].get<double>() <= 1.0);
    CHECK(static_cast<double>(b["start_ns"].get<std::int64_t>()) / 1e9 ==
          Approx(d["start_s"].get<double>()).margin(1e-6));
    CHECK(static_cast<double>(b["end_ns"].get<std::int64_t>()) / 1e9 == Approx(d["end_s"].get<double>()).margin(1e-6));
    if (partials_by_start.count(b["start_ns"].get<std::int64_t>())) ++with_partials;
  }
  // Answers of a second and more are decoded in 300 ms steps: each shows partials.
  CHECK(with_partials == static_cast<int>(finals.size()));

  // Words with times inside their segment (with the pre- and post-roll), in order, and posteriors.
  const auto details = of_type(records, "record");
  REQUIRE(details.size() == finals.size());
  for (std::size_t i = 0; i < details.size(); ++i) {
    const json& f = details[i]["body"]["fields"];
    INFO("transcript " << i + 1 << ": " << f.dump());
    CHECK(f["text"] == finals[i]["body"]["text"]);
    REQUIRE(!f["words"].empty());
    double previous_end = f["start_s"].get<double>() - 0.2 - 1e-6;
    std::string joined;
    for (const auto& w : f["words"]) {
      CHECK(w["start_s"].get<double>() >= previous_end - 1e-6);
      CHECK(w["end_s"].get<double>() > w["start_s"].get<double>());
      CHECK(w["confidence"].get<double>() >= 0.0);
      CHECK(w["confidence"].get<double>() <= 1.0);
      previous_end = w["end_s"].get<double>();
      joined += (joined.empty() ? "" : " ") + w["word"].get<std::string>();
    }
    CHECK(previous_end <= f["end_s"].get<double>() + 0.15 + 0.011);
    CHECK(joined == f["text"]);
    CHECK(f["decode_s"].get<double>() > 0.0);
  }
}

TEST_CASE("a pause after a recognised mid-sentence word does not end the turn", "[audio][stt][turn][flite]") {
  TempDir dir;
  // 1.4 s pauses: longer than the 1 s threshold, shorter than the 2 s the mid-sentence rule gives.
  const std::vector<std::vector<std::string>> answers = {
      {"I went to the park with my", "sister and her little dog."},
      {"We talked about work and", "then we had lunch."},
  };
  const auto rec = speak(dir, "pauses", answers, 1.4, 2.5);

  SECTION("with the transcripts, each answer is one turn") {
    const auto turns = with_label(run(dir, rec, "with-text", true), "end_of_turn");
    REQUIRE(turns.size() == 2);
    for (std::size_t i = 0; i < turns.size(); ++i) {
      const json& d = turns[i]["body"]["data"];
      INFO("answer " << i + 1 << " heard as \"" << d["text"].get<std::string>() << "\"");
      CHECK(d["segments"].get<int>() == 2);
      CHECK(d["mid_sentence"] == false);  // it ended on a whole sentence
      CHECK(d["speech_s"].get<double>() == Approx(rec.speech_s[i]).epsilon(0.10));
      CHECK(audio_test::word_errors(audio_test::normalised_words(rec.said[i]),
                                    audio_test::normalised_words(d["text"].get<std::string>())) <= 2);
    }
  }
  SECTION("without them, the VAD alone ends each answer at the pause") {
    CHECK(with_label(run(dir, rec, "without-text", false), "end_of_turn").size() == 4);
  }
}

TEST_CASE("vita transcribe prints the transcript, and with --json words and durations", "[audio][stt][cli][flite]") {
  TempDir dir;
  const std::vector<std::vector<std::string>> answers = {{"My daughter called me and we talked about her new job."},
                                                         {"I slept well for the first time in weeks."}};
  const auto rec = speak(dir, "two", answers, 0.0, 1.5);
  const std::string vita = vita::test::shell_quote(VITA_EXE);
  const std::string file = vita::test::shell_quote(rec.file.string());

  const auto as_json = vita::test::run_command("env VITA_PLUGIN_PATH= " + vita + " transcribe " + file + " --json");
  INFO(as_json.out);
  REQUIRE(as_json.status == 0);
  const json r = json::parse(as_json.out.substr(as_json.out.find('{')));
  const std::string said = rec.said[0] + " " + rec.said[1];
  const auto reference = audio_test::normalised_words(said);
  CHECK(audio_test::word_errors(reference, audio_test::normalised_words(r["text"].get<std::string>())) <= 4);
  const double total_speech = rec.speech_s[0] + rec.speech_s[1];
  const auto sound = vita::audio::read_sound_file(rec.file);
  const double audio_s = static_cast<double>(sound.frames()) / sound.rate;
  CHECK(r["speech_s"].get<double>() == Approx(total_speech).epsilon(0.10));
  CHECK(r["audio_s"].get<double>() == Approx(audio_s).margin(0.03));
  CHECK(r["silence_s"].get<double>() == Approx(audio_s - r["speech_s"].get<double>()).margin(1e-6));
  CHECK(r["confidence"].get<double>() > 0.2);
  CHECK(r["confidence"].get<double>() <= 1.0);
  REQUIRE(r["segments"].size() == 2);
  CHECK(r["segments"][0]["start_s"].get<double>() == Approx(rec.onset_s[0]).margin(0.1));
  CHECK(r["segments"][1]["start_s"].get<double>() == Approx(rec.onset_s[1]).margin(0.1));
  REQUIRE(r["words"].size() >= reference.size() - 4);
  for (const auto& w : r["words"]) {
    CHECK(w["start_s"].get<double>() >= 0.0);
    CHECK(w["end_s"].get<double>() <= audio_s + 1e-6);
  }

  const auto as_text = vita::test::run_command("env VITA_PLUGIN_PATH= " + vita + " transcribe " + file);
  REQUIRE(as_text.status == 0);
  CHECK(as_text.out.find(r["text"].get<std::string>()) != std::string::npos);
  CHECK(as_text.out.find("speech ") != std::string::npos);

  // Bad input: a clear message and the documented exit codes.
  const auto missing =
      vita::test::run_command(vita + " transcribe " + vita::test::shell_quote((dir / "nope.wav").string()));
  CHECK(missing.status == 1);
  CHECK(missing.out.find("nope.wav: no such file") != std::string::npos);
  const auto not_audio = vita::test::run_command(vita + " transcribe " +
                                                 vita::test::shell_quote(dir.write("x.wav", "not audio").string()));
  CHECK(not_audio.status == 1);
  CHECK(not_audio.out.find("x.wav") != std::string::npos);
  const auto backend = vita::test::run_command(vita + " transcribe " + file + " --backend vosk");
  CHECK(backend.status == 2);
  CHECK(backend.out.find("--backend is pocketsphinx or openai, got 'vosk'") != std::string::npos);
}

// The race this guards against: the recogniser decoded an open segment up to all the audio it
// had, so when its audio ran ahead of the VAD's events (a file read at full speed, a busy VAD,
// a VAD holding its audio for a turn's words), it decoded past the end of the speech into the
// next answer, and the next segment's final came out empty. Here the VAD reads the file in
// real time while the recogniser has all of it within milliseconds: the race at its worst,
// every time. The segments and their words must be those of a run where both read at full
// speed, and each answer's words must be in its own final.
TEST_CASE("the recogniser decodes the same segments however far its audio runs ahead of the VAD",
          "[audio][stt][flite]") {
  TempDir dir;
  const auto lines = coaching_answers();
  REQUIRE(lines.size() >= 3);
  const std::vector<std::vector<std::string>> answers = {{lines[0]}, {lines[1]}, {lines[2]}};
  const auto rec = speak(dir, "three", answers, 0.0, 1.5);

  const auto finals_of = [](const std::vector<json>& records) {
    std::vector<json> finals;
    for (const auto& t : of_type(records, "text"))
      if (t["body"]["final"].get<bool>()) finals.push_back(t["body"]);
    return finals;
  };
  const auto fast = finals_of(run(dir, rec, "fast", true));
  const auto ahead_records = run(dir, rec, "ahead", true, true);
  const auto ahead = finals_of(ahead_records);
  REQUIRE(fast.size() == answers.size());
  REQUIRE(ahead.size() == answers.size());
  const auto turns = with_label(ahead_records, "end_of_turn");
  REQUIRE(turns.size() == answers.size());
  for (std::size_t i = 0; i < answers.size(); ++i) {
    INFO("answer " << i + 1 << " \"" << rec.said[i] << "\": at full speed \"" << fast[i]["text"].get<std::string>()
                   << "\", with the audio ahead of the VAD \"" << ahead[i]["text"].get<std::string>() << "\"");
    const auto reference = audio_test::normalised_words(rec.said[i]);
    CHECK(audio_test::word_errors(reference, audio_test::normalised_words(ahead[i]["text"].get<std::string>())) * 3 <=
          reference.size());
    CHECK(ahead[i]["text"] == fast[i]["text"]);
    CHECK(ahead[i]["start_ns"] == fast[i]["start_ns"]);
    CHECK(ahead[i]["end_ns"] == fast[i]["end_ns"]);
    CHECK(turns[i]["body"]["data"]["text"] == ahead[i]["text"]);
  }
}
