// detector.speech_features in a real pipeline run by the `vita` binary: flite speech played by
// sensor.audio_file at 44.1 kHz (so the node resamples), turns from detector.vad, everything
// recorded by utility.recorder.
#include "../audio/audio_helpers.hpp"

#include <vita_speech/egemaps.hpp>

using audio_test::json;
using audio_test::read_records;
using audio_test::TempDir;
namespace fs = std::filesystem;

namespace {

std::vector<json> from_source(const std::vector<json>& records, const std::string& source) {
  std::vector<json> out;
  for (const auto& r : records)
    if (r["source"] == source) out.push_back(r);
  return out;
}

}  // namespace

TEST_CASE("sensor.audio_file -> detector.vad -> detector.speech_features on flite speech",
          "[speech_features][pipeline]") {
  TempDir dir;
  // Two answers: a female voice (slt) then a male one (rms), 1.5 s apart, over faint noise.
  const auto female =
      audio_test::flite_say(dir / "a.wav", "I went for a long walk by the river with my sister.", "slt");
  const auto male = audio_test::flite_say(dir / "b.wav", "My colleague brought me coffee on Monday morning.", "rms");
  REQUIRE(female.rate == 16000);
  REQUIRE(male.rate == 16000);
  std::vector<float> x = audio_test::silence(16000, 0.5);
  audio_test::append(x, female.samples);
  audio_test::append(x, audio_test::silence(16000, 1.5));
  audio_test::append(x, male.samples);
  audio_test::append(x, audio_test::silence(16000, 1.5));
  audio_test::mix(x, audio_test::noise(16000, static_cast<double>(x.size()) / 16000, -65.0, 4));
  const double duration_s = static_cast<double>(x.size()) / 16000;
  const auto wav = audio_test::write_wav(dir / "answers.wav", 16000, x);

  const auto pipeline = dir.write(
      "p.toml", audio_test::pipeline_header("features") +
                    "[[node]]\nid = \"mic\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" + wav.string() +
                    "\", realtime = false, rate = 44100, chunk_ms = 20 }\n\n"
                    "[[node]]\nid = \"vad\"\nplugin = \"detector.vad\"\n"
                    "inputs = { audio = { from = \"mic/audio\", queue = 64, policy = \"block\" } }\n\n"
                    "[[node]]\nid = \"features\"\nplugin = \"detector.speech_features\"\n"
                    "inputs = { audio = { from = \"mic/audio\", queue = 64, policy = \"block\" }, turns = "
                    "\"vad/end_of_turn\" }\n\n"
                    "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" +
                    (dir / "rec.jsonl").string() +
                    "\" }\ninputs = { in = [{ from = \"features/frames\", queue = 4096, policy = \"block\" }, "
                    "{ from = \"features/seconds\", queue = 64, policy = \"block\" }, "
                    "{ from = \"features/turn\", queue = 16, policy = \"block\" }, \"vad/end_of_turn\"] }\n");
  const auto r = audio_test::vita_run(pipeline);
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto records = read_records(dir / "rec.jsonl");

  // Every 10 ms frame, named as openSMILE's LLD CSV, in order and nothing dropped.
  const auto frames = from_source(records, "features/frames");
  const auto expected_frames = static_cast<long>((x.size() - 960) / 160 + 1);
  CHECK(std::abs(static_cast<long>(frames.size()) - expected_frames) <= 1);  // resampling rounds the length
  REQUIRE(frames.size() > 100);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    REQUIRE(frames[i]["seq"] == i + 1);
    REQUIRE(frames[i]["body"]["values"]["frameTime"].get<double>() == Approx(0.01 * static_cast<double>(i)));
  }
  for (const auto& name : vita::speech::lld_names()) CHECK(frames[100]["body"]["values"].contains(name));

  // One summary per second of audio, the last one partial.
  const auto seconds = from_source(records, "features/seconds");
  CHECK(static_cast<double>(seconds.size()) == Approx(std::ceil(duration_s - 0.05)).margin(1.0));
  for (std::size_t i = 0; i < seconds.size(); ++i) CHECK(seconds[i]["body"]["values"]["t_s"] == static_cast<double>(i));
  CHECK(seconds[0]["body"]["values"]["frames"] == 100.0);

  // One functional summary per end of turn, over the span the VAD measured, and the VAD's
  // end_of_input passed on after the last.
  const auto on_turn = from_source(records, "features/turn");
  REQUIRE(!on_turn.empty());
  CHECK(on_turn.back()["body"]["label"] == "end_of_input");
  std::vector<json> turns, ends;
  for (const auto& e : on_turn)
    if (e["body"]["label"] == "speech_features") turns.push_back(e);
  for (const auto& e : from_source(records, "vad/end_of_turn"))
    if (e["body"]["label"] == "end_of_turn") ends.push_back(e);
  REQUIRE(ends.size() == 2);
  REQUIRE(turns.size() == 2);
  CHECK(on_turn.size() == 3);
  std::vector<double> f0;
  for (std::size_t i = 0; i < 2; ++i) {
    INFO("turn " << i + 1);
    const auto& d = turns[i]["body"]["data"];
    CHECK(d["turn"] == i + 1);
    CHECK(d["start_s"].get<double>() == Approx(ends[i]["body"]["data"]["start_s"].get<double>()));
    CHECK(d["end_s"].get<double>() == Approx(ends[i]["body"]["data"]["end_s"].get<double>()));
    const auto& f = d["features"];
    INFO(f.dump(1));
    // Plausible ranges for clean read speech.
    CHECK(f["voicedFraction"].get<double>() > 0.3);
    CHECK(f["voicedFraction"].get<double>() < 0.95);
    CHECK(f["Loudness_sma3_amean"].get<double>() > 0.2);
    CHECK(f["HNRdBACF_sma3nz_amean"].get<double>() > 2.0);
    CHECK(f["HNRdBACF_sma3nz_amean"].get<double>() < 30.0);
    CHECK(f["jitterLocal_sma3nz_amean"].get<double>() < 0.08);
    CHECK(f["shimmerLocaldB_sma3nz_amean"].get<double>() < 3.0);
    CHECK(f["F1frequency_sma3nz_amean"].get<double>() > 250.0);
    CHECK(f["F1frequency_sma3nz_amean"].get<double>() < 1000.0);
    CHECK(f["alphaRatio_sma3_amean"].get<double>() < 0.0);  // speech has most energy below 1 kHz
    CHECK(f["hammarbergIndex_sma3_amean"].get<double>() > 0.0);
    CHECK(f["VoicedSegmentsPerSec"].get<double>() > 1.0);
    CHECK(f["VoicedSegmentsPerSec"].get<double>() < 8.0);
    f0.push_back(f["F0semitoneFrom27.5Hz_sma3nz_amean"].get<double>());
  }
  // slt speaks at about 170-200 Hz (31-34 semitones above 27.5 Hz), rms about 100-130 Hz (22-27).
  CHECK(f0[0] > 28.0);
  CHECK(f0[0] < 38.0);
  CHECK(f0[1] > 18.0);
  CHECK(f0[1] < 29.0);
  CHECK(f0[0] - f0[1] > 4.0);
}

TEST_CASE("detector.speech_features refuses an F0 range that is empty", "[speech_features][pipeline]") {
  TempDir dir;
  const auto wav = audio_test::write_wav(dir / "t.wav", 16000, audio_test::sine(16000, 200.0, 0.2, 0.3));
  const auto pipeline = dir.write(
      "p.toml", audio_test::pipeline_header("bad") +
                    "[[node]]\nid = \"mic\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" + wav.string() +
                    "\", realtime = false }\n\n[[node]]\nid = \"features\"\nplugin = \"detector.speech_features\"\n"
                    "params = { min_f0_hz = 300, max_f0_hz = 200 }\ninputs = { audio = \"mic/audio\" }\n");
  const auto r = audio_test::vita_run(pipeline);
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Catch::Contains("features") && Catch::Contains("min_f0_hz") && Catch::Contains("max_f0_hz"));
}
