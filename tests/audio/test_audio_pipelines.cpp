// The audio plugins in real pipelines run by the real `vita` binary: sensor.audio_file feeding
// a recorder, actuator.speaker and detector.vad, as tests, demos and replays use them.
#include "audio_helpers.hpp"

#include <vita_audio/resampler.hpp>

#include <chrono>

using audio_test::json;
using audio_test::read_records;
using audio_test::TempDir;
using audio_test::with_label;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

std::vector<json> audio_records(const std::vector<json>& records) {
  std::vector<json> out;
  for (const auto& r : records)
    if (r["type"] == "audio") out.push_back(r);
  return out;
}

long long total_frames(const std::vector<json>& chunks) {
  long long n = 0;
  for (const auto& c : chunks) n += c["body"]["frames"].get<long long>();
  return n;
}

std::string file_player(const fs::path& file, const std::string& extra = "") {
  return "[[node]]\nid = \"mic\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" + file.string() + "\"" +
         (extra.empty() ? "" : ", " + extra) + " }\n\n";
}

std::string recorder(const std::string& id, const fs::path& file, const std::string& inputs) {
  return "[[node]]\nid = \"" + id + "\"\nplugin = \"utility.recorder\"\nparams = { file = \"" + file.string() +
         "\" }\ninputs = { in = " + inputs + " }\n\n";
}

}  // namespace

TEST_CASE("sensor.audio_file plays a WAV as fast as possible, resampled, with an end mark", "[audio][audio_file]") {
  TempDir dir;
  const auto wav = audio_test::write_wav(dir / "tone.wav", 44100, audio_test::sine(44100, 440.0, 1.25, 0.5));
  const auto pipeline = dir.write(
      "p.toml", audio_test::pipeline_header("play") +
                    file_player(wav, "realtime = false, rate = 16000, chunk_ms = 20") +
                    recorder("rec", dir / "rec.jsonl", "{ from = \"mic/audio\", queue = 8, policy = \"block\" }"));
  const auto r = audio_test::vita_run(pipeline);
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto chunks = audio_records(read_records(dir / "rec.jsonl"));
  REQUIRE(chunks.size() >= 62);          // 1.25 s in 20 ms chunks
  CHECK(total_frames(chunks) == 20000);  // exactly 1.25 s at 16 kHz
  for (std::size_t i = 0; i < chunks.size(); ++i) {
    INFO("chunk " << i);
    CHECK(chunks[i]["body"]["rate"] == 16000);
    CHECK(chunks[i]["body"]["channels"] == 1);
    CHECK(chunks[i]["body"]["format"] == "f32le");
    CHECK(chunks[i]["seq"] == i + 1);  // nothing dropped
    CHECK(chunks[i]["body"].contains("end") == (i + 1 == chunks.size()));
  }
  CHECK(chunks.back()["body"]["end"] == true);
}

TEST_CASE("sensor.audio_file reads FLAC and mixes stereo down to mono", "[audio][audio_file]") {
  TempDir dir;
  vita::audio::SoundData stereo;
  stereo.rate = 22050;
  stereo.channels = 2;
  const auto left = audio_test::sine(22050, 300.0, 0.5, 0.4);
  for (float s : left) {
    stereo.samples.push_back(s);
    stereo.samples.push_back(-s);
  }
  vita::audio::write_sound_file(dir / "st.flac", stereo);
  const auto pipeline = dir.write(
      "p.toml", audio_test::pipeline_header("flac") + file_player(dir / "st.flac", "realtime = false, mono = true") +
                    recorder("rec", dir / "rec.jsonl", "{ from = \"mic/audio\", queue = 8, policy = \"block\" }"));
  const auto r = audio_test::vita_run(pipeline);
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto chunks = audio_records(read_records(dir / "rec.jsonl"));
  REQUIRE(!chunks.empty());
  CHECK(total_frames(chunks) == static_cast<long long>(left.size()));
  CHECK(chunks.front()["body"]["channels"] == 1);
  CHECK(chunks.front()["body"]["rate"] == 22050);
}

TEST_CASE("sensor.audio_file in real time takes the file's own duration", "[audio][audio_file]") {
  TempDir dir;
  const auto wav = audio_test::write_wav(dir / "n.wav", 16000, audio_test::noise(16000, 1.0, -30.0));
  const auto pipeline = dir.write("p.toml", audio_test::pipeline_header("rt") + file_player(wav, "chunk_ms = 50") +
                                                recorder("rec", dir / "rec.jsonl", "\"mic/audio\""));
  const auto started = std::chrono::steady_clock::now();
  const auto r = audio_test::vita_run(pipeline);
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto chunks = audio_records(read_records(dir / "rec.jsonl"));
  REQUIRE(chunks.size() == 20);
  // Each chunk is due once its 50 ms have passed, so the run cannot be shorter than the file
  // (an upper bound would only measure how busy the machine is, so there is none).
  CHECK(took_s >= 1.0);
}

TEST_CASE("sensor.audio_file loops until the pipeline is stopped", "[audio][audio_file]") {
  TempDir dir;
  // 0.1 s of audio and a stop after 4 s: more than two passes even when the machine is so busy
  // that the pipeline takes seconds to start.
  const auto wav = audio_test::write_wav(dir / "short.wav", 16000, audio_test::noise(16000, 0.1, -30.0));
  const auto pipeline =
      dir.write("p.toml", audio_test::pipeline_header("loop") + file_player(wav, "loop = true, chunk_ms = 20") +
                              recorder("rec", dir / "rec.jsonl", "\"mic/audio\""));
  const auto r = vita::test::run_command("env VITA_PLUGIN_PATH= timeout -s INT 4 " + vita::test::shell_quote(VITA_EXE) +
                                         " run " + vita::test::shell_quote(pipeline.string()));
  INFO(r.out);
  const auto chunks = audio_records(read_records(dir / "rec.jsonl"));
  CHECK(total_frames(chunks) > 2 * 1600);
  for (const auto& c : chunks) CHECK_FALSE(c["body"].contains("end"));
}

TEST_CASE("sensor.audio_file names the file and the reason when it cannot play it", "[audio][audio_file]") {
  TempDir dir;
  SECTION("missing") {
    const auto missing = dir / "nowhere" / "answer.wav";
    const auto pipeline = dir.write("p.toml", audio_test::pipeline_header("missing") + file_player(missing) +
                                                  recorder("rec", dir / "rec.jsonl", "\"mic/audio\""));
    const auto r = audio_test::vita_run(pipeline);
    INFO(r.out);
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("mic") && Contains("file") && Contains(missing.string()) && Contains("no such file"));
  }
  SECTION("not a sound file") {
    const auto text = dir.write("notes.wav", "these are not samples\n");
    const auto pipeline = dir.write("p.toml", audio_test::pipeline_header("bad") + file_player(text) +
                                                  recorder("rec", dir / "rec.jsonl", "\"mic/audio\""));
    const auto r = audio_test::vita_run(pipeline);
    INFO(r.out);
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains(text.string()) && Contains("cannot read as a sound file"));
  }
  SECTION("a rate the resampler cannot reach") {
    const auto wav = audio_test::write_wav(dir / "t.wav", 16000, audio_test::noise(16000, 0.1, -30.0));
    const auto pipeline = dir.write("p.toml", audio_test::pipeline_header("rate") + file_player(wav, "rate = 44101") +
                                                  recorder("rec", dir / "rec.jsonl", "\"mic/audio\""));
    const auto r = audio_test::vita_run(pipeline);
    INFO(r.out);
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("rate") && Contains("44101"));
  }
}

TEST_CASE("actuator.speaker writes one WAV per utterance and reports its playback", "[audio][speaker]") {
  TempDir dir;
  const auto tone = audio_test::sine(16000, 500.0, 0.8, 0.5);
  const auto wav = audio_test::write_wav(dir / "line.wav", 16000, tone);
  const auto out = dir / "spoken";
  const auto pipeline =
      dir.write("p.toml", audio_test::pipeline_header("speak") + file_player(wav, "realtime = false") +
                              "[[node]]\nid = \"speaker\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" +
                              out.string() +
                              "\" }\ninputs = { audio = { from = \"mic/audio\", queue = 8, policy = \"block\" } }\n\n" +
                              recorder("rec", dir / "rec.jsonl", "[\"speaker/events\", \"speaker/spoken\"]"));
  const auto r = audio_test::vita_run(pipeline);
  INFO(r.out);
  REQUIRE(r.status == 0);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(out)) files.push_back(e.path());
  REQUIRE(files.size() == 1);
  CHECK(files[0].filename() == "utterance-0001.wav");
  const auto played = vita::audio::read_sound_file(files[0]);
  CHECK(played.rate == 16000);
  REQUIRE(played.samples.size() == tone.size());
  for (std::size_t i = 0; i < tone.size(); ++i) REQUIRE(played.samples[i] == Approx(tone[i]).margin(1.0 / 32768));

  const auto records = read_records(dir / "rec.jsonl");
  const auto start = with_label(records, "playback_start");
  const auto end = with_label(records, "playback_end");
  const auto spoken = with_label(records, "spoken");
  REQUIRE(start.size() == 1);
  REQUIRE(end.size() == 1);
  REQUIRE(spoken.size() == 1);
  CHECK(end[0]["body"]["data"]["seconds"].get<double>() == Approx(0.8));
  CHECK(end[0]["body"]["data"]["file"] == files[0].string());
  CHECK(end[0]["body"]["data"]["index"] == 1);
  CHECK(start[0]["t_steady_ns"].get<long long>() <= end[0]["t_steady_ns"].get<long long>());
}

TEST_CASE("actuator.speaker refuses an ALSA device that does not exist, at configure time", "[audio][speaker]") {
  TempDir dir;
  const auto wav = audio_test::write_wav(dir / "line.wav", 16000, audio_test::sine(16000, 500.0, 0.2, 0.5));
  auto speaker = [&](const std::string& params) {
    return dir.write("p.toml", audio_test::pipeline_header("alsa") + file_player(wav, "realtime = false") +
                                   "[[node]]\nid = \"speaker\"\nplugin = \"actuator.speaker\"\nparams = { " + params +
                                   " }\ninputs = { audio = \"mic/audio\" }\n");
  };
  const auto r = audio_test::vita_run(speaker("device = \"vita_no_such_device\""));
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("speaker") && Contains("device") &&
                        Contains("cannot open ALSA playback device 'vita_no_such_device'"));
  const auto none = audio_test::vita_run(speaker(""));
  INFO(none.out);
  CHECK(none.status == 1);
  CHECK_THAT(none.out, Contains("directory") && Contains("device"));
}

TEST_CASE("sensor.microphone refuses a capture device that does not exist, at configure time", "[audio][microphone]") {
  TempDir dir;
  const auto pipeline = dir.write("p.toml", audio_test::pipeline_header("mic") +
                                                "[[node]]\nid = \"mic\"\nplugin = \"sensor.microphone\"\n"
                                                "params = { device = \"vita_no_such_capture\", rate = 16000 }\n\n" +
                                                recorder("rec", dir / "rec.jsonl", "\"mic/audio\""));
  const auto r = audio_test::vita_run(pipeline);
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("mic") && Contains("device") &&
                        Contains("cannot open ALSA capture device 'vita_no_such_capture'"));
}
