// sensor.simulated_microphone's room carries the robot's voice (`echo`) back to the microphone
// as a robot's body and a room do: later than the speaker's `played` (the sound card's buffer,
// the air), and with a reverberant tail that decays in the room's reverberation time. The
// room's recording is kept by actuator.speaker; the real plugins and `vita run`.
#include "../audio/audio_helpers.hpp"

#include <vita_audio/sound_file.hpp>

using audio_test::TempDir;
namespace fs = std::filesystem;

namespace {

constexpr int kRate = 16000;

// `sound` played by the robot's speaker (actuator.speaker in real time, at the room's speed)
// into the room (`echo`) and, when `dry_too`, the same samples into the room directly (`in`,
// heard at once); returns the room's recording. `room` holds more of the microphone's
// parameters.
std::vector<float> record_room(const TempDir& dir, const std::vector<float>& sound, const std::string& room,
                               bool dry_too, double speedup = 1.0) {
  static int runs = 0;
  const std::string name = "room-" + std::to_string(++runs);
  const fs::path wav = audio_test::write_wav(dir.path() / (name + "-sound.wav"), kRate, sound);
  const std::string pace = "speedup = " + std::to_string(speedup);
  std::string p = audio_test::pipeline_header(name);
  p += "[[node]]\nid = \"src\"\nplugin = \"sensor.audio_file\"\nparams = { file = \"" + wav.string() +
       "\", realtime = false, stop_at_end = false }\n\n";
  p += "[[node]]\nid = \"robot\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" +
       (dir.path() / (name + "-robot")).string() + "\", realtime = true, " + pace +
       " }\ninputs = { audio = { from = \"src/audio\", queue = 4096, policy = \"block\" } }\n\n";
  const std::string played = "{ from = \"robot/played\", queue = 4096, policy = \"block\" }";
  p += "[[node]]\nid = \"mic\"\nplugin = \"sensor.simulated_microphone\"\nparams = { noise_db = -120.0, "
       "whole_utterances = false, " +
       pace + ", " + room + " }\ninputs = { " + (dry_too ? "in = " + played + ", " : std::string()) +
       "echo = " + played + " }\n\n";
  p += "[[node]]\nid = \"rec\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" +
       (dir.path() / name).string() +
       "\", idle_ms = 0 }\ninputs = { audio = { from = \"mic/audio\", queue = 4096, policy = \"block\" } }\n\n";
  p += "[tree]\nroot = \"wait\"\n\n[tree.nodes.wait]\ntype = \"Wait\"\nms = " +
       std::to_string(static_cast<int>(2000 / speedup) + 300) + "\n";
  const auto r = audio_test::vita_run(dir.write(name + ".toml", p));
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto recorded = vita::audio::read_sound_file(dir.path() / name / "utterance-0001.wav");
  REQUIRE(recorded.rate == kRate);
  return recorded.samples;
}

// Start times (s) of the sounds in `x`: runs of 1 ms windows louder than -40 dBFS, separated by
// at least 50 ms of quieter ones.
std::vector<double> onsets(const std::vector<float>& x) {
  const std::size_t w = kRate / 1000;
  std::vector<double> out;
  double last_loud = -1.0;
  for (std::size_t i = 0; i + w <= x.size(); i += w) {
    double sum = 0;
    for (std::size_t j = i; j < i + w; ++j) sum += static_cast<double>(x[j]) * x[j];
    if (10.0 * std::log10(sum / static_cast<double>(w) + 1e-20) < -40.0) continue;
    const double t = static_cast<double>(i) / kRate;
    if (last_loud < 0 || t - last_loud > 0.05) out.push_back(t);
    last_loud = t;
  }
  return out;
}

double energy(const std::vector<float>& x, double from_s, double to_s) {
  double sum = 0;
  const auto a = static_cast<std::size_t>(std::max(0.0, from_s) * kRate);
  const auto b = std::min(x.size(), static_cast<std::size_t>(to_s * kRate));
  for (std::size_t i = a; i < b; ++i) sum += static_cast<double>(x[i]) * x[i];
  return sum;
}

std::vector<float> click_at(double at_s) {
  auto s = audio_test::silence(kRate, 1.2);
  audio_test::mix(s, audio_test::sine(kRate, 1000.0, 0.02, 0.5), static_cast<std::size_t>(at_s * kRate));
  return s;
}

}  // namespace

TEST_CASE("the room: the robot's voice reaches the microphone echo_delay_ms after the speaker played it",
          "[echo][room]") {
  TempDir dir;
  // A click played by the robot's speaker, and the same samples played into the room at once:
  // two clicks at the microphone, the echo's later by the delay (within the room's 20 ms
  // chunk and the speaker's 5 ms tick: the dry sound starts at the next chunk, the echo ends
  // its chunk there).
  struct Case {
    std::string params;
    double delay_s;
    double speedup;
  };
  for (const Case& c : {Case{"echo_rt60_ms = 0", 0.120, 1.0},  // the default delay
                        Case{"echo_rt60_ms = 0, echo_delay_ms = 300", 0.300, 1.0},
                        Case{"echo_rt60_ms = 0, echo_delay_ms = 0", 0.0, 1.0},
                        // On the room's clock, however fast it runs (the room's time magnifies the
                        // wall clock's jitter as much).
                        Case{"echo_rt60_ms = 0, echo_delay_ms = 300", 0.300, 2.0}}) {
    INFO(c.params << ", speedup " << c.speedup);
    const auto at = onsets(record_room(dir, click_at(0.3), c.params + ", echo_gain_db = 0", true, c.speedup));
    INFO("clicks at " << ::Catch::Detail::stringify(at));
    if (c.delay_s == 0.0) {
      REQUIRE(at.size() == 1);  // dry and echo at once
      continue;
    }
    REQUIRE(at.size() == 2);
    CHECK(at[1] - at[0] == Approx(c.delay_s).margin(0.02 + 0.02 * c.speedup));
  }
}

TEST_CASE("the room: the robot's voice rings on with the room's reverberation", "[echo][room]") {
  TempDir dir;
  // 50 ms of noise from the speaker alone, at the room's defaults but for the level.
  auto sound = audio_test::silence(kRate, 1.5);
  const auto burst = audio_test::noise(kRate, 0.05, -10.0, 3);
  audio_test::mix(sound, burst, static_cast<std::size_t>(0.3 * kRate));
  const auto x = record_room(dir, sound, "echo_gain_db = 0", false);
  const auto at = onsets(x);
  REQUIRE(!at.empty());
  const double start = at[0], end = start + 0.05;
  double direct = 0;
  for (float v : burst) direct += static_cast<double>(v) * v;
  // All of it but the direct sound is the room's: 10 dB under it by default.
  const double total = energy(x, start - 0.01, static_cast<double>(x.size()) / kRate);
  CHECK(10.0 * std::log10((total - direct) / direct) == Approx(-10.0).margin(2.0));
  // It decays by 60 dB in 400 ms (the default rt60): 30 dB from one 100 ms window to one 200 ms later.
  const double early = energy(x, end + 0.05, end + 0.15), late = energy(x, end + 0.25, end + 0.35);
  CHECK(10.0 * std::log10(early / late) == Approx(30.0).margin(6.0));
  // And without reverberation it stops with the direct sound.
  const auto dry = record_room(dir, sound, "echo_gain_db = 0, echo_rt60_ms = 0", false);
  const auto dry_at = onsets(dry);
  REQUIRE(!dry_at.empty());
  CHECK(energy(dry, dry_at[0] + 0.07, dry_at[0] + 0.5) < 1e-6 * direct);
}
