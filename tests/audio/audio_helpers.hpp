// Shared by the audio tests: synthetic signals, sound files, flite speech, and pipelines run
// with the real `vita` binary and the real plugins.
#pragma once

#include <vita_audio/sound_file.hpp>

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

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

inline void append(std::vector<float>& to, const std::vector<float>& more) { to.insert(to.end(), more.begin(), more.end()); }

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
inline vita::audio::SoundData flite_say(const fs::path& file, const std::string& text, const std::string& voice = "slt") {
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

}  // namespace audio_test
