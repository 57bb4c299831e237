// The end of the audio flushes the recogniser: a recording that stops right after the speech
// (a trimmed file, a clip cut from a video), or in the middle of a word, is transcribed at its
// end, without waiting for a second of silence that never comes. Every flite voice Debian
// ships, each trimmed to 0, 0.1 and 0.3 s after its last sound: the words must be close to
// those PocketSphinx gives on the same audio with 1 s of silence added, and the last segment
// must have been ended by the end of the stream (not by a wait that ran out).
#include "../plugin/test_helpers.hpp"
#include "audio_helpers.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/vita.hpp>
#include <vita_audio/stream_marks.hpp>
#include <vita_test/plugin_node.hpp>

#include <algorithm>
#include <iostream>

using audio_test::json;
using audio_test::TempDir;
namespace fs = std::filesystem;

namespace {

// detector.stt_pocketsphinx's default post_roll_ms: the audio decoded after the end of speech.
constexpr double kPostRollS = 0.15;

std::vector<float> padded(std::vector<float> x, int rate) {
  audio_test::append(x, audio_test::silence(rate, 1.0));
  return x;
}

// `vita transcribe FILE --json`, as a user runs it.
json transcribe(const fs::path& wav) {
  const auto r = vita::test::run_command("env VITA_PLUGIN_PATH= " + vita::test::shell_quote(VITA_EXE) + " transcribe " +
                                         vita::test::shell_quote(wav.string()) + " --json");
  INFO(r.out);
  REQUIRE(r.status == 0);
  // The words came with the end of the stream, not after the VAD gave up waiting for them.
  CHECK(r.out.find("no final transcript") == std::string::npos);
  return json::parse(r.out.substr(r.out.find('{')));
}

std::vector<std::string> words_of(const json& transcript) {
  return audio_test::normalised_words(transcript["text"].get<std::string>());
}

// Word error rate of `heard` against `reference`.
double wer(const std::vector<std::string>& reference, const std::vector<std::string>& heard) {
  return static_cast<double>(audio_test::word_errors(reference, heard)) / static_cast<double>(reference.size());
}

bool last_segment_ended_by_stream(const json& transcript) {
  return !transcript["segments"].empty() && transcript["segments"].back().value("end_of_stream", false);
}

}  // namespace

TEST_CASE("speech that runs to the end of the file, or nearly, is transcribed at the end of the stream",
          "[audio][stt][end_of_stream][flite]") {
  TempDir dir;
  // Every flite voice in Debian, each with its own sentence (kal speaks at 8 kHz).
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"rms", "We went hiking in the mountains last weekend."},
      {"slt", "I finished the difficult report and my team was happy with it."},
      {"awb", "My brother called me and we laughed for an hour."},
      {"kal", "I cooked dinner for my family on Sunday evening."},
  };
  double wer_sum = 0;
  int runs = 0;
  for (const auto& [voice, sentence] : cases) {
    const auto said = audio_test::flite_say(dir / (voice + ".wav"), sentence, voice);
    for (const double trailing_s : {0.0, 0.1, 0.3}) {
      INFO("voice " << voice << ", " << trailing_s << " s after the speech: \"" << sentence << "\"");
      const auto trimmed = audio_test::trim_after_speech(said.samples, said.rate, trailing_s);
      const std::string name = voice + "-" + std::to_string(static_cast<int>(trailing_s * 10));
      const json cut = transcribe(audio_test::write_wav(dir / (name + ".wav"), said.rate, trimmed));
      const json reference =
          transcribe(audio_test::write_wav(dir / (name + "-padded.wav"), said.rate, padded(trimmed, said.rate)));
      INFO("trimmed: \"" << cut["text"].get<std::string>() << "\", padded: \"" << reference["text"].get<std::string>()
                         << "\"");
      const auto ref_words = words_of(reference);
      REQUIRE(ref_words.size() >= 3);
      const auto heard = words_of(cut);
      REQUIRE_FALSE(heard.empty());
      const double rate = wer(ref_words, heard);
      std::cout << "  end of stream " << name << ": wer " << rate << " vs padded  \"" << cut["text"].get<std::string>()
                << "\"\n";
      CHECK(rate <= 0.25);
      wer_sum += rate;
      ++runs;
      // The last segment was ended by the stream's end exactly when the file stops before the
      // end of its speech (as the VAD found it) and the recogniser's post-roll; with the file cut
      // at the last sound, always; with a second of silence after, never.
      const double audio_s = static_cast<double>(trimmed.size()) / said.rate;
      const double needed_s = cut["segments"].back()["end_s"].get<double>() + kPostRollS;
      if (std::abs(needed_s - audio_s) > 0.002) CHECK(last_segment_ended_by_stream(cut) == (needed_s > audio_s));
      if (trailing_s == 0.0) CHECK(last_segment_ended_by_stream(cut));
      CHECK_FALSE(last_segment_ended_by_stream(reference));
      CHECK(cut["audio_s"].get<double>() == Approx(audio_s).margin(0.03));
    }
  }
  std::cout << "  end of stream: mean wer against the padded audio " << wer_sum / runs << " over " << runs
            << " files\n";
}

TEST_CASE("a stream that stops in the middle of a word is transcribed up to there",
          "[audio][stt][end_of_stream][flite]") {
  TempDir dir;
  for (const auto& [voice, sentence] : std::vector<std::pair<std::string, std::string>>{
           {"slt", "Yesterday I walked to the market and bought fresh bread."},
           {"rms", "The children painted a picture of our garden."}}) {
    INFO("voice " << voice << ": \"" << sentence << "\"");
    const auto said = audio_test::flite_say(dir / (voice + ".wav"), sentence, voice);
    // The word in the middle of the sentence, as PocketSphinx times it in the whole recording.
    const json whole =
        transcribe(audio_test::write_wav(dir / (voice + "-whole.wav"), said.rate, padded(said.samples, said.rate)));
    const auto& words = whole["words"];
    REQUIRE(words.size() >= 5);
    const json& middle = words[words.size() / 2];
    const double cut_s = (middle["start_s"].get<double>() + middle["end_s"].get<double>()) / 2;
    INFO("cut at " << cut_s << " s, inside \"" << middle["word"].get<std::string>() << "\"");
    const std::vector<float> head(said.samples.begin(),
                                  said.samples.begin() + static_cast<std::ptrdiff_t>(cut_s * said.rate));

    const json cut = transcribe(audio_test::write_wav(dir / (voice + "-cut.wav"), said.rate, head));
    const json reference =
        transcribe(audio_test::write_wav(dir / (voice + "-cut-padded.wav"), said.rate, padded(head, said.rate)));
    INFO("cut: \"" << cut["text"].get<std::string>() << "\", padded: \"" << reference["text"].get<std::string>()
                   << "\"");
    const auto heard = words_of(cut);
    REQUIRE_FALSE(heard.empty());
    CHECK(last_segment_ended_by_stream(cut));
    const auto ref_words = words_of(reference);
    REQUIRE(ref_words.size() >= 2);
    CHECK(wer(ref_words, heard) <= 0.34);
    // The words before the cut are those of the whole sentence.
    std::vector<std::string> before;
    for (std::size_t i = 0; i < words.size() / 2; ++i) before.push_back(words[i]["word"].get<std::string>());
    const std::vector<std::string> heard_before(
        heard.begin(), heard.begin() + static_cast<std::ptrdiff_t>(std::min(heard.size(), before.size())));
    CHECK(wer(before, heard_before) <= 0.34);
  }
}

namespace {

// detector.vad of the plugin library, its handlers called directly.
struct VadUnderTest {
  std::shared_ptr<vita::Node> node;
  vita::testing::RecordingContext ctx;

  explicit VadUnderTest(const json& params) {
    static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
    node = vita::test::configured_node(registry, "detector.vad", params);
    node->start(ctx);
  }
  // `x` in 20 ms chunks, the last with the stream's end mark.
  void play(const std::vector<float>& x, int rate) {
    const std::size_t chunk = static_cast<std::size_t>(rate / 50);
    for (std::size_t i = 0; i < x.size(); i += chunk) {
      vita::msg::AudioChunk c;
      c.rate = rate;
      c.channels = 1;
      c.samples.assign(x.begin() + static_cast<std::ptrdiff_t>(i),
                       x.begin() + static_cast<std::ptrdiff_t>(std::min(x.size(), i + chunk)));
      vita::Message m = c.to_message();
      vita::audio::write_mark(m, vita::audio::StreamMark{i + chunk >= x.size(), ""});
      node->on_message(ctx, vita::Input{"audio", m});
    }
  }
  void final_text(const std::string& text, double start_s, double end_s, bool end_mark) {
    vita::msg::Text t;
    t.text = text;
    t.start_ns = static_cast<std::int64_t>(start_s * 1e9);
    t.end_ns = static_cast<std::int64_t>(end_s * 1e9);
    vita::Message m = t.to_message();
    vita::audio::write_mark(m, vita::audio::StreamMark{end_mark, ""});
    node->on_message(ctx, vita::Input{"text", m});
  }
  std::vector<std::string> turn_labels() const {
    std::vector<std::string> out;
    for (const auto& [port, m] : ctx.published)
      if (port == "end_of_turn") out.push_back(vita::msg::Event::from_message(m).label);
    return out;
  }
};

}  // namespace

TEST_CASE("detector.vad ends the turn waiting for its words on the recogniser's end mark, not on its timer",
          "[audio][vad][end_of_stream]") {
  // Speech that runs to the end of the audio: the turn waits for its last segment's words.
  auto x = audio_test::noise(16000, 1.0, -60.0);
  audio_test::append(x, audio_test::sine(16000, 800.0, 1.0, 0.2));
  VadUnderTest vad(json{{"wait_for_transcript_ms", 60000}});
  vad.play(x, 16000);
  CHECK(vad.turn_labels().empty());

  SECTION("a final that does not cover the speech's end leaves it waiting") {
    vad.final_text("some words", 1.0, 1.5, false);
    CHECK(vad.turn_labels().empty());
  }
  SECTION("the same final with the recogniser's end mark ends the turn, then the input") {
    vad.final_text("some words", 1.0, 1.5, true);
    const auto labels = vad.turn_labels();
    REQUIRE(labels == std::vector<std::string>{"end_of_turn", "end_of_input"});
    const auto turn = vita::msg::Event::from_message(vad.ctx.published.back().second);
    CHECK(turn.data["reason"] == "end of audio");
    for (const auto& [port, m] : vad.ctx.published)
      if (port == "end_of_turn" && vita::msg::Event::from_message(m).label == "end_of_turn") {
        const auto data = vita::msg::Event::from_message(m).data;
        CHECK(data["text"] == "some words");
        CHECK(data["at_end_of_audio"] == true);
      }
  }
}

// A spoken session driven by a recording (sensor.audio_file -> detector.vad and the recogniser
// -> the session's coachee/end_of_turn, with detector.speech_features for each turn), whose
// last answer stops right after its speech: the session still records that answer, its words
// and its features, and then ends at the end of the input.
TEST_CASE("an audio-driven session whose last answer is trimmed right after the speech records that answer",
          "[audio][session][end_of_stream][flite]") {
  TempDir dir;
  const std::vector<std::string> answers = {"I went to the lake with my parents on Saturday.",
                                            "We had a picnic and the weather was lovely."};
  std::vector<float> x;
  int rate = 16000;
  for (std::size_t i = 0; i < answers.size(); ++i) {
    const auto said = audio_test::flite_say(dir / "answer.wav", answers[i], "rms");
    rate = said.rate;
    audio_test::append(x, audio_test::silence(rate, 1.5));
    audio_test::append(x,
                       i + 1 < answers.size() ? said.samples : audio_test::trim_after_speech(said.samples, rate, 0.0));
  }
  const auto wav = audio_test::write_wav(dir / "answers.wav", rate, x);
  // What PocketSphinx hears in the same answers with a second of silence after the last.
  const json reference = transcribe(audio_test::write_wav(dir / "answers-padded.wav", rate, padded(x, rate)));
  REQUIRE(reference["segments"].size() == answers.size());

  const fs::path configs = fs::path(VITA_SOURCE_DIR) / "configs";
  const auto robot = dir.write(
      "robot.toml",
      "[[node]]\nid = \"robot\"\nplugin = \"actuator.console\"\ninputs = { utterance = \"tree/say\" }\n\n"
      "[[node]]\nid = \"mic\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" +
          wav.string() +
          "\", realtime = false, stop_at_end = false }\n\n"
          "[[node]]\nid = \"stt\"\nplugin = \"detector.stt_pocketsphinx\"\n"
          "inputs = { audio = { from = \"mic/audio\", queue = 4096, policy = \"block\" }, "
          "vad = { from = \"coachee/events\", queue = 256, policy = \"block\" } }\n\n"
          "[[node]]\nid = \"coachee\"\nplugin = \"detector.vad\"\nparams = { wait_for_transcript_ms = 60000 }\n"
          "inputs = { audio = { from = \"mic/audio\", queue = 64, policy = \"block\" }, "
          "text = { from = \"stt/text\", queue = 256 } }\n\n"
          "[[node]]\nid = \"features\"\nplugin = \"detector.speech_features\"\nparams = { publish_frames = false }\n"
          "inputs = { audio = { from = \"mic/audio\", queue = 4096, policy = \"block\" }, "
          "turns = { from = \"coachee/end_of_turn\", queue = 64, policy = \"block\" } }\n\n"
          "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" +
          (dir / "rec.jsonl").string() +
          "\" }\ninputs = { in = [{ from = \"features/turn\", queue = 64, policy = \"block\" }, "
          "{ from = \"coachee/end_of_turn\", queue = 64, policy = \"block\" }] }\n\n"
          "[wire.session]\nspeech_features = { from = \"features/turn\", queue = 64, policy = \"block\" }\n");
  const auto pipeline = dir.write(
      "session.toml", "include = [\"" + (configs / "parts/session-nodes.toml").string() + "\", \"" +
                          (configs / "parts/session-tree.toml").string() + "\", \"" +
                          (configs / "policies/scripted.toml").string() + "\", \"" +
                          (configs / "language/template.toml").string() + "\", \"" +
                          (configs / "safety/local.toml").string() + "\", \"" + robot.string() +
                          "\"]\n\n[pipeline]\nname = \"recorded-answers\"\nlog_level = \"warn\"\nplugin_paths = [\"" +
                          std::string(VITA_PLUGIN_DIR) + "\"]\n");
  const auto r = audio_test::vita_run(
      pipeline, "--coachee A01 --week 1 --set " +
                    vita::test::shell_quote("session.records=\"" + (dir / "records").string() + "\""));
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(r.out.find("no final transcript") == std::string::npos);

  std::vector<fs::path> sessions;
  for (const auto& e : fs::directory_iterator(dir / "records" / "A01")) sessions.push_back(e.path());
  REQUIRE(sessions.size() == 1);
  std::ifstream meta_in(sessions[0] / "session.json");
  CHECK(json::parse(meta_in)["end_reason"] == "end_of_input");
  std::vector<json> turns;
  std::ifstream in(sessions[0] / "turns.jsonl");
  for (std::string line; std::getline(in, line);) turns.push_back(json::parse(line));
  REQUIRE(turns.size() == answers.size());  // the last answer too
  for (std::size_t i = 0; i < turns.size(); ++i) {
    INFO("answer " << i + 1 << ": \"" << answers[i] << "\", recorded \"" << turns[i]["coachee_text"].get<std::string>()
                   << "\", padded \"" << reference["segments"][i]["text"].get<std::string>() << "\"");
    CHECK(turns[i]["measured"] == "audio");
    const auto heard = audio_test::normalised_words(turns[i]["coachee_text"].get<std::string>());
    REQUIRE_FALSE(heard.empty());
    CHECK(wer(audio_test::normalised_words(reference["segments"][i]["text"].get<std::string>()), heard) <= 0.25);
  }
  // One turn each in the VAD's end_of_turn and in the features' functionals, the last ones
  // flushed by the end of the audio. (Whether a turn's features reach its line of turns.jsonl
  // is a race here: this robot says its lines at once, and the session writes a line without
  // them when the next turn or the end comes first.)
  const auto records = audio_test::read_records(dir / "rec.jsonl");
  const auto ends = audio_test::with_label(records, "end_of_turn");
  REQUIRE(ends.size() == answers.size());
  CHECK(ends.back()["body"]["data"]["at_end_of_audio"] == true);
  const auto features = audio_test::with_label(records, "speech_features");
  REQUIRE(features.size() == answers.size());
  for (std::size_t i = 0; i < features.size(); ++i) {
    const json& f = features[i]["body"]["data"];
    CHECK(f["end_s"] == ends[i]["body"]["data"]["end_s"]);
    CHECK(f["frames"].get<int>() > 100);
    if (turns[i]["speech_features"].is_object()) CHECK(turns[i]["speech_features"]["end_s"] == f["end_s"]);
  }
  // Each passed the end on once, after its last turn.
  std::vector<std::string> ended_by;
  for (const auto& e : audio_test::with_label(records, "end_of_input"))
    ended_by.push_back(e["source"].get<std::string>());
  std::sort(ended_by.begin(), ended_by.end());
  CHECK(ended_by == std::vector<std::string>{"coachee/end_of_turn", "features/turn"});
  CHECK(records.back()["body"]["label"] == "end_of_input");
}
