// sensor.simulated_microphone's room carries the robot's voice (`echo`) back to the microphone
// as a robot's body and a room do: later than the speaker's `played` (the sound card's buffer,
// the air), and with a reverberant tail that decays in the room's reverberation time. The
// room's recording is kept by actuator.speaker; the real plugins and `vita run`.
#include "../audio/audio_helpers.hpp"

#include <vita_audio/sound_file.hpp>

using audio_test::json;
using audio_test::TempDir;
namespace fs = std::filesystem;

namespace {

constexpr int kRate = 16000;
std::vector<json> last_stamps;  // record_room's: robot/played and mic/audio, with their stamps
std::string last_log;           // and what `vita run` printed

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
  p += "[[node]]\nid = \"stamps\"\nplugin = \"utility.recorder\"\nparams = { file = \"" +
       (dir.path() / (name + "-stamps.jsonl")).string() +
       "\" }\ninputs = { in = [{ from = \"robot/played\", queue = 100000 }, { from = \"mic/audio\", queue = 100000 }] "
       "}\n\n";
  p += "[[node]]\nid = \"rec\"\nplugin = \"actuator.speaker\"\nparams = { directory = \"" +
       (dir.path() / name).string() +
       "\", idle_ms = 0 }\ninputs = { audio = { from = \"mic/audio\", queue = 4096, policy = \"block\" } }\n\n";
  p += "[tree]\nroot = \"wait\"\n\n[tree.nodes.wait]\ntype = \"Wait\"\nms = " +
       std::to_string(static_cast<int>((static_cast<double>(sound.size()) / kRate + 0.8) * 1000 / speedup) + 300) +
       "\n";
  const auto r = audio_test::vita_run(dir.write(name + ".toml", p));
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto recorded = vita::audio::read_sound_file(dir.path() / name / "utterance-0001.wav");
  REQUIRE(recorded.rate == kRate);
  last_stamps = audio_test::read_records(dir.path() / (name + "-stamps.jsonl"));
  last_log = r.out;
  return recorded.samples;
}

// The room's delay of the played sample `played_sample` (of the speaker's stream) to the
// recording's sample `heard_sample`, in room seconds, from the messages' stamps: when the
// speaker published the chunk that held the sample (it ends with the sample just played), and
// the room's clock, whose chunk k is due at start + k chunk durations (the earliest stamp
// minus its due time: a chunk is never published before it is due).
double measured_delay(std::size_t played_sample, std::size_t heard_sample, double speedup) {
  std::int64_t played_ns = -1, start_ns = std::numeric_limits<std::int64_t>::max();
  std::size_t played = 0, chunk = 0;
  const double sample_ns = 1e9 / kRate / speedup;
  for (const auto& r : last_stamps) {
    const auto frames = r["body"]["frames"].get<std::size_t>();
    const auto stamp = r["t_steady_ns"].get<std::int64_t>();
    if (r["source"] == "robot/played") {
      if (played_ns < 0 && played + frames > played_sample)
        played_ns = stamp - static_cast<std::int64_t>(static_cast<double>(played + frames - played_sample) * sample_ns);
      played += frames;
    } else {
      start_ns = std::min(start_ns, stamp - static_cast<std::int64_t>(static_cast<double>(chunk + frames) * sample_ns));
      chunk += frames;
    }
  }
  REQUIRE(played_ns >= 0);
  const double heard_ns = static_cast<double>(start_ns) + static_cast<double>(heard_sample) * sample_ns;
  return (heard_ns - static_cast<double>(played_ns)) * 1e-9 * speedup;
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

// `count` clicks (20 ms of 1 kHz) every 400 ms from 0.2 s, in silence long enough for them;
// `clicks` gets the sample each starts at.
std::vector<float> clicks_every_400ms(int count, std::vector<std::size_t>& clicks) {
  auto sound = audio_test::silence(kRate, 0.5 + 0.4 * count);
  for (int i = 0; i < count; ++i) {
    clicks.push_back(static_cast<std::size_t>((0.2 + 0.4 * i) * kRate));
    audio_test::mix(sound, audio_test::sine(kRate, 1000.0, 0.02, 0.5), clicks.back());
  }
  return sound;
}

}  // namespace

TEST_CASE("the room: the robot's voice reaches the microphone echo_delay_ms after the speaker played it",
          "[echo][room]") {
  TempDir dir;
  // Clicks from the speaker every 400 ms over 8 s: each is heard the delay after it was played
  // (within the room's 20 ms chunk and the bus's latency), at the end of the line as at its
  // start, and on the room's clock however fast it runs.
  std::vector<std::size_t> clicks;
  const auto sound = clicks_every_400ms(20, clicks);
  struct Case {
    std::string params;
    double delay_s;
    double speedup;
  };
  for (const Case& c : {Case{"", 0.120, 1.0},  // the default delay
                        Case{"echo_delay_ms = 300, ", 0.300, 1.0}, Case{"echo_delay_ms = 40, ", 0.040, 1.0},
                        Case{"echo_delay_ms = 300, ", 0.300, 2.0}}) {
    INFO(c.params << "speedup " << c.speedup);
    const auto at = onsets(record_room(dir, sound, c.params + "echo_rt60_ms = 0, echo_gain_db = -6", false, c.speedup));
    INFO("clicks heard at " << ::Catch::Detail::stringify(at));
    REQUIRE(at.size() == clicks.size());
    for (std::size_t i = 0; i < clicks.size(); ++i) {
      INFO("click " << i);
      CHECK(measured_delay(clicks[i], static_cast<std::size_t>(at[i] * kRate), c.speedup) ==
            Approx(c.delay_s).margin(0.025 + 0.01 * c.speedup));
    }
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

// A loudspeaker right at the microphone (echo_delay_ms 0): each chunk the speaker played belongs
// in audio heard before its `played` reached the room. The room publishes its audio latency_ms
// after hearing it, so the robot's voice still goes where its stamp says; published
// at once (the default), it comes later than played, by the bus's delay and up to a chunk, and
// the node says so.
TEST_CASE("the room: the robot's voice that reaches the room late is still heard when it was played", "[echo][room]") {
  TempDir dir;
  std::vector<std::size_t> clicks;
  const auto sound = clicks_every_400ms(10, clicks);
  const std::string room = "echo_delay_ms = 0, echo_rt60_ms = 0, echo_gain_db = -6";
  const auto at = onsets(record_room(dir, sound, room + ", latency_ms = 100", false));
  INFO(last_log);
  INFO("clicks heard at " << ::Catch::Detail::stringify(at));
  REQUIRE(at.size() == clicks.size());
  // Within 2 ms (the onsets are found in 1 ms windows; on 2026-12-24 they were within 0.9 ms).
  for (std::size_t i = 0; i < clicks.size(); ++i) {
    INFO("click " << i);
    CHECK(measured_delay(clicks[i], static_cast<std::size_t>(at[i] * kRate), 1.0) == Approx(0.0).margin(0.002));
  }
  CHECK(last_log.find("came after the room had published") == std::string::npos);

  // Without the capture's latency (the default) the same clicks come late, and the room says so.
  const auto late = onsets(record_room(dir, sound, room + ", latency_ms = 0", false));
  INFO(last_log);
  REQUIRE(late.size() == clicks.size());
  double latest = 0;
  for (std::size_t i = 0; i < clicks.size(); ++i)
    latest = std::max(latest, measured_delay(clicks[i], static_cast<std::size_t>(late[i] * kRate), 1.0));
  CHECK(latest > 0.002);  // some 4 ms on an idle machine, more on a busy one
  CHECK(last_log.find("came after the room had published") != std::string::npos);
}
