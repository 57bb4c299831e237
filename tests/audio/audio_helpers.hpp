// Shared by the audio tests: synthetic signals, sound files, flite speech, and pipelines run
// with the real `vita` binary and the real plugins.
#pragma once

#include <vita_audio/sound_file.hpp>

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

namespace audio_test {

namespace fs = std::filesystem;
using nlohmann::json;
using vita::test::TempDir;

constexpr double kPi = 3.14159265358979323846;

inline std::vector<float> sine(int rate, double hz, double seconds, double amplitude, double phase = 0.0) {
  std::vector<float> s(static_cast<std::size_t>(std::lround(seconds * rate)));
  for (std::size_t i = 0; i < s.size(); ++i) {
    s[i] = static_cast<float>(amplitude * std::sin(2.0 * kPi * hz * static_cast<double>(i) / rate + phase));
  }
  return s;
}

// White noise whose mean square is `level_db` dBFS.
inline std::vector<float> noise(int rate, double seconds, double level_db, unsigned seed = 7) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> d(0.0, std::pow(10.0, level_db / 20.0));
  std::vector<float> s(static_cast<std::size_t>(std::lround(seconds * rate)));
  for (auto& x : s) x = static_cast<float>(d(gen));
  return s;
}

inline std::vector<float> silence(int rate, double seconds) {
  return std::vector<float>(static_cast<std::size_t>(std::lround(seconds * rate)), 0.0f);
}

inline void append(std::vector<float>& to, const std::vector<float>& more) {
  to.insert(to.end(), more.begin(), more.end());
}

// Adds `b` into `a` from sample `at` on.
inline void mix(std::vector<float>& a, const std::vector<float>& b, std::size_t at = 0) {
  for (std::size_t i = 0; i < b.size() && at + i < a.size(); ++i) a[at + i] += b[i];
}

inline fs::path write_wav(const fs::path& file, int rate, const std::vector<float>& mono) {
  vita::audio::SoundData d;
  d.rate = rate;
  d.channels = 1;
  d.samples = mono;
  vita::audio::write_sound_file(file, d, vita::audio::SampleEncoding::float32);
  return file;
}

// Synthesises `text` with the flite command-line tool (Debian's flite) into `file` (16 kHz mono).
inline vita::audio::SoundData flite_say(const fs::path& file, const std::string& text,
                                        const std::string& voice = "slt") {
  const auto r = vita::test::run_command("flite -voice " + voice + " -t " + vita::test::shell_quote(text) + " -o " +
                                         vita::test::shell_quote(file.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
  return vita::audio::read_sound_file(file);
}

// The span of `samples` between the first and the last 5 ms window louder than -40 dBFS: the
// speech of a clean synthesised utterance, which has no background noise at all.
struct Span {
  double start_s = 0, end_s = 0;
};
inline Span loud_span(const std::vector<float>& samples, int rate, double threshold_db = -40.0) {
  const std::size_t w = static_cast<std::size_t>(rate / 200);
  Span span{-1, -1};
  for (std::size_t i = 0; i + w <= samples.size(); i += w) {
    double sum = 0;
    for (std::size_t j = i; j < i + w; ++j) sum += static_cast<double>(samples[j]) * samples[j];
    if (10.0 * std::log10(sum / static_cast<double>(w) + 1e-12) > threshold_db) {
      if (span.start_s < 0) span.start_s = static_cast<double>(i) / rate;
      span.end_s = static_cast<double>(i + w) / rate;
    }
  }
  return span;
}

// `x` up to `trailing_s` after its last sample louder than -60 dBFS (under the quietest speech
// flite makes): a recording trimmed right after the speech. Silence is added when the
// recording has less than that after its last sound.
inline std::vector<float> trim_after_speech(const std::vector<float>& x, int rate, double trailing_s) {
  constexpr float kSilent = 0.001f;
  std::size_t last = x.size();
  while (last > 0 && std::abs(x[last - 1]) <= kSilent) --last;
  REQUIRE(last > 0);
  const std::size_t keep = std::min(x.size(), last + static_cast<std::size_t>(std::lround(trailing_s * rate)));
  std::vector<float> out(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(keep));
  append(out, silence(rate, trailing_s - static_cast<double>(keep - last) / rate));
  return out;
}

inline std::string pipeline_header(const std::string& name) {
  return "[pipeline]\nname = \"" + name + "\"\nplugin_paths = [\"" + std::string(VITA_PLUGIN_DIR) +
         "\"]\nlog_level = \"warn\"\n\n";
}

inline vita::test::CommandResult vita_run(const fs::path& pipeline, const std::string& extra = "") {
  return vita::test::run_command("env VITA_PLUGIN_PATH= " + vita::test::shell_quote(VITA_EXE) + " run " +
                                 vita::test::shell_quote(pipeline.string()) + " " + extra);
}

// utility.recorder's lines.
inline std::vector<json> read_records(const fs::path& file) {
  std::vector<json> out;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) out.push_back(json::parse(line));
  return out;
}

inline std::vector<json> with_label(const std::vector<json>& records, const std::string& label) {
  std::vector<json> out;
  for (const auto& r : records)
    if (r["type"] == "event" && r["body"]["label"] == label) out.push_back(r);
  return out;
}

// A recogniser behind detector.vad on a file: sensor.audio_file "mic" (as fast as possible,
// not stopping at the file's end) -> `recogniser` (its plugin and params; id "stt", inputs
// audio and vad wired here) and detector.vad "coachee" (with `vad_params`, and the
// recogniser's words on `text` when `words_to_vad`); a recorder of the turns, the texts and the
// transcripts into `out`. The run ends on the VAD's end_of_input, after the last turn's words.
// With `vad_in_real_time` the VAD reads the same file from a second sensor.audio_file "live" in
// real time (in other chunks), so the recogniser's audio runs seconds ahead of the VAD's events.
inline std::string recogniser_pipeline(const fs::path& wav, const fs::path& out, const std::string& recogniser,
                                       const std::string& vad_params, bool words_to_vad,
                                       bool vad_in_real_time = false) {
  const std::string vad_audio = vad_in_real_time ? "live/audio" : "mic/audio";
  const std::string live = vad_in_real_time
                               ? "[[node]]\nid = \"live\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" +
                                     wav.string() + "\", realtime = true, chunk_ms = 30, stop_at_end = false }\n\n"
                               : "";
  return pipeline_header("recogniser") +
         "[[node]]\nid = \"mic\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" + wav.string() +
         "\", realtime = false, stop_at_end = false }\n\n" + live + "[[node]]\nid = \"stt\"\n" + recogniser +
         "\ninputs = { audio = { from = \"mic/audio\", queue = 4096, policy = \"block\" }, "
         "vad = { from = \"coachee/events\", queue = 256, policy = \"block\" } }\n\n"
         "[[node]]\nid = \"coachee\"\nplugin = \"detector.vad\"\nparams = { " +
         vad_params + " }\ninputs = { audio = { from = \"" + vad_audio + "\", queue = 16, policy = \"block\" }" +
         (words_to_vad ? ", text = \"stt/text\"" : "") +
         " }\n\n[[node]]\nid = \"rec\"\nplugin = \"utility.recorder\"\nparams = { file = \"" + out.string() +
         "\" }\ninputs = { in = [{ from = \"coachee/end_of_turn\", policy = \"block\" }, "
         "{ from = \"stt/text\", queue = 4096, policy = \"block\" }, "
         "{ from = \"stt/transcripts\", queue = 256, policy = \"block\" }] }\n\n"
         "[tree]\nroot = \"listen\"\n\n[tree.nodes.listen]\ntype = \"WaitMessage\"\ntopic = \"coachee/end_of_turn\"\n"
         "match = { label = \"end_of_input\" }\ntimeout_ms = 600000\n";
}

// Lower-case words without punctuation ("Thank you, this was nice." -> thank you this was
// nice), the form recognisers' transcripts are scored in.
inline std::vector<std::string> normalised_words(const std::string& text) {
  std::vector<std::string> words;
  std::string w;
  for (char ch : text + " ") {
    const auto c = static_cast<unsigned char>(ch);
    if (std::isalnum(c) || ch == '\'') {
      w += static_cast<char>(std::tolower(c));
    } else if (!w.empty()) {
      words.push_back(w);
      w.clear();
    }
  }
  return words;
}

// Word-level edit distance (substitutions, insertions, deletions) of `hypothesis` to
// `reference`: the numerator of the word error rate.
inline std::size_t word_errors(const std::vector<std::string>& reference, const std::vector<std::string>& hypothesis) {
  std::vector<std::size_t> row(hypothesis.size() + 1), next(hypothesis.size() + 1);
  for (std::size_t j = 0; j <= hypothesis.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= reference.size(); ++i) {
    next[0] = i;
    for (std::size_t j = 1; j <= hypothesis.size(); ++j) {
      const std::size_t substitute = row[j - 1] + (reference[i - 1] == hypothesis[j - 1] ? 0 : 1);
      next[j] = std::min({substitute, row[j] + 1, next[j - 1] + 1});
    }
    std::swap(row, next);
  }
  return row[hypothesis.size()];
}

}  // namespace audio_test
