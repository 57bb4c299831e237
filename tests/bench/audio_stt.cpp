// detector.stt_pocketsphinx as a session uses it: coaching answers spoken by flite (rms) in one
// file, sensor.audio_file -> detector.vad -> the recogniser, the run ending on the VAD's
// end_of_input. The recogniser reports, per final, the audio it decoded and its thread's CPU
// time; their ratio is the real-time factor on one core. The whole run's wall time over the
// file's duration is reported beside it (the VAD, the bus and waiting for the words included).
#include "bench.hpp"

#include <vita_audio/sound_file.hpp>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace vita_bench {

namespace {

std::vector<std::string> coaching_answers() {
  std::vector<std::string> lines;
  std::ifstream in(fs::path(VITA_BENCH_SOURCE_DIR) / "plugins/detector/stt_pocketsphinx/fixtures/coaching_answers.txt");
  for (std::string line; std::getline(in, line);)
    if (!line.empty() && line[0] != '#') lines.push_back(line);
  if (lines.empty()) throw std::runtime_error("no coaching answers to speak");
  return lines;
}

// The answers with flite's rms voice, 1.5 s of silence between them, into one WAV file.
double speak(const ScratchDir& dir, const std::vector<std::string>& lines, const fs::path& out) {
  vita::audio::SoundData all;
  all.rate = 16000;
  all.channels = 1;
  for (const auto& line : lines) {
    const fs::path wav = dir.path() / "line.wav";
    std::string quoted = "'";
    for (char c : line) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
    quoted += "'";
    if (std::system(("flite -voice rms -t " + quoted + " -o " + wav.string()).c_str()) != 0)
      throw std::runtime_error("flite failed (is Debian's flite installed?)");
    const auto said = vita::audio::read_sound_file(wav);
    all.rate = said.rate;
    all.samples.insert(all.samples.end(), static_cast<std::size_t>(1.5 * said.rate), 0.0f);
    all.samples.insert(all.samples.end(), said.samples.begin(), said.samples.end());
  }
  all.samples.insert(all.samples.end(), static_cast<std::size_t>(1.5 * all.rate), 0.0f);
  vita::audio::write_sound_file(out, all, vita::audio::SampleEncoding::pcm16);
  return static_cast<double>(all.samples.size()) / all.rate;
}

std::string stt_pipeline(const fs::path& wav, const fs::path& record) {
  std::ostringstream p;
  p << pipeline_header("bench-stt", "inproc", VITA_PLUGIN_DIR, "tick_hz = 50")
    << "[[node]]\nid = \"mic\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" << wav.string()
    << "\", realtime = false, stop_at_end = false }\n\n"
    << "[[node]]\nid = \"stt\"\nplugin = \"detector.stt_pocketsphinx\"\n"
    << "inputs = { audio = { from = \"mic/audio\", queue = 100000, policy = \"block\" }, "
       "vad = { from = \"vad/events\", queue = 1000, policy = \"block\" } }\n\n"
    << "[[node]]\nid = \"vad\"\nplugin = \"detector.vad\"\nparams = { wait_for_transcript_ms = 60000 }\n"
    << "inputs = { audio = { from = \"mic/audio\", queue = 64, policy = \"block\" }, text = \"stt/text\" }\n\n"
    << "[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" << record.string()
    << "\" }\ninputs = { in = [{ from = \"stt/transcripts\", queue = 1000, policy = \"block\" }] }\n\n"
    << "[tree]\nroot = \"listen\"\n\n[tree.nodes.listen]\ntype = \"WaitMessage\"\ntopic = \"vad/end_of_turn\"\n"
    << "match = { label = \"end_of_input\" }\ntimeout_ms = 3600000\n";
  return p.str();
}

}  // namespace

nlohmann::json run_stt(const Settings& settings) {
  auto lines = coaching_answers();
  if (settings.quick) lines.resize(std::min<std::size_t>(lines.size(), 3));
  ScratchDir dir;
  const fs::path wav = dir.path() / "answers.wav";
  const double file_s = speak(dir, lines, wav);
  std::printf("\n== detector.stt_pocketsphinx: real-time factor on one core (%zu answers, %.1f s of audio) ==\n",
              lines.size(), file_s);

  const ForeignLoad load;
  auto runtime = make_runtime(dir.write("stt.toml", stt_pipeline(wav, dir.path() / "rec.jsonl")));
  const auto w0 = std::chrono::steady_clock::now();
  runtime->start();
  if (runtime->wait() != vita::core::RunOutcome::tree_success) throw std::runtime_error("stt pipeline failed");
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  runtime->stop();

  double audio_s = 0, cpu_s = 0, decode_wall_s = 0;
  std::size_t finals = 0, words = 0;
  std::ifstream in(dir.path() / "rec.jsonl");
  for (std::string text; std::getline(in, text);) {
    const auto f = nlohmann::json::parse(text)["body"]["fields"];
    audio_s += f["audio_s"].get<double>();
    cpu_s += f["decode_cpu_s"].get<double>();
    decode_wall_s += f["decode_s"].get<double>();
    words += f["words"].size();
    ++finals;
  }
  if (audio_s <= 0) throw std::runtime_error("the recogniser decoded no audio");
  const double rtf_cpu = cpu_s / audio_s, rtf_decode_wall = decode_wall_s / audio_s, rtf_run = wall / file_s;
  std::printf("  %zu finals, %zu words; decoded %.1f s of speech (with pre/post-roll)\n", finals, words, audio_s);
  std::printf("  rtf cpu (decoder thread CPU / speech decoded)   %.3f\n", rtf_cpu);
  std::printf("  rtf wall (decoder wall time / speech decoded)   %.3f\n", rtf_decode_wall);
  std::printf("  whole run wall / file duration (file read at full speed) %.3f\n", rtf_run);
  return {{"answers", lines.size()},
          {"file_s", file_s},
          {"speech_decoded_s", audio_s},
          {"finals", finals},
          {"words", words},
          {"rtf_cpu", rtf_cpu},
          {"rtf_decode_wall", rtf_decode_wall},
          {"run_wall_over_file", rtf_run},
          {"foreign_load", load.finish()}};
}

}  // namespace vita_bench
