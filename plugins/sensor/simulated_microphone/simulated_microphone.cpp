// sensor.simulated_microphone: a microphone in a simulated room. It delivers audio as a live
// microphone does, one chunk per chunk duration, made of the room's noise plus whatever sound
// is played into the room on `in` (a simulated coachee's synthesised voice) and, on `echo`, the
// robot's own voice as its speaker plays it, at the level the room carries it back. A headless voice session thus hears
// silence between answers, which end-of-turn detection needs, and runs without a sound card.
//
// `speedup` runs the room's clock faster than the wall clock: durations measured from the
// audio (stream time) stay right, and a session runs that many times faster.
//
// A synthesiser streams its audio as it goes, and on a busy machine it may go slower than the
// room's clock: played as it comes, the coachee's answer would have pauses the script never
// had, and the VAD would cut it into turns. With `whole_utterances`, sound that names its
// utterance (a TTS stream's marks) starts playing only once the utterance's end mark has come,
// so every answer is spoken into the room as it was synthesised, however slowly that was.
#include <vita/vita.hpp>

#include <vita_audio/resampler.hpp>
#include <vita_audio/stream_marks.hpp>
#include <vita_audio/vad.hpp>

#include <spdlog/spdlog.h>

#include <cmath>
#include <deque>
#include <map>
#include <optional>
#include <random>

namespace {

class SimulatedMicrophone final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c(
        "sensor.simulated_microphone", vita::Kind::sensor,
        "A microphone in a simulated room: room noise plus the sound played into it, paced like a live one");
    c.optional_input("in", "audio", "Sound played into the room (any rate, mixed to mono); several sources mix");
    c.optional_input("echo", "audio",
                     "The robot's voice as played (actuator.speaker's `played`), heard back at echo_gain_db");
    c.output("audio", "audio", "Mono f32 chunks of chunk_ms at `rate`, one per chunk duration / speedup");
    c.param("rate", vita::ParamType::integer, "Samples per second").def(16000).range(8000, 96000);
    c.param("chunk_ms", vita::ParamType::integer, "Duration of each chunk").def(20).range(5, 1000);
    c.param("noise_db", vita::ParamType::number, "Room noise level, dBFS mean square (-120: none)")
        .def(-60.0)
        .range(-120, 0);
    c.param("gain_db", vita::ParamType::number, "Gain applied to the sound played into the room")
        .def(0.0)
        .range(-60, 20);
    c.param("echo_gain_db", vita::ParamType::number,
            "Level of the robot's voice at the microphone, relative to the played signal")
        .def(-20.0)
        .range(-80, 20);
    c.param("speedup", vita::ParamType::number, "How much faster than the wall clock the room's time runs")
        .def(1.0)
        .range(0.1, 100);
    c.param("seed", vita::ParamType::integer, "Seed of the noise").def(1).at_least(0);
    c.param("whole_utterances", vita::ParamType::boolean,
            "Sound on `in` marked with an utterance id is played only once that utterance's end mark has come "
            "(a slow synthesiser does not put pauses into it)")
        .def(true);
    return c;
  }

  void configure(const vita::Params& p) override {
    rate_ = static_cast<int>(p.get<long long>("rate"));
    chunk_ms_ = static_cast<int>(p.get<long long>("chunk_ms"));
    chunk_frames_ = static_cast<std::size_t>(std::lround(rate_ * chunk_ms_ / 1000.0));
    const double noise_db = p.get<double>("noise_db");
    noise_sigma_ = noise_db <= -120.0 ? 0.0 : std::pow(10.0, noise_db / 20.0);
    gain_ = static_cast<float>(std::pow(10.0, p.get<double>("gain_db") / 20.0));
    echo_gain_ = static_cast<float>(std::pow(10.0, p.get<double>("echo_gain_db") / 20.0));
    speedup_ = p.get<double>("speedup");
    gen_.seed(static_cast<std::mt19937::result_type>(p.get<long long>("seed")));
    whole_utterances_ = p.get<bool>("whole_utterances");
  }

  void start(vita::Context& ctx) override {
    started_ns_ = vita::steady_now_ns();
    period_ns_ = static_cast<std::int64_t>(static_cast<double>(chunk_ms_) * 1e6 / speedup_);
    ctx.add_timer(std::chrono::nanoseconds(std::max<std::int64_t>(period_ns_, 1'000'000)));
  }

  void on_message(vita::Context&, const vita::Input& in) override {
    const auto chunk = vita::msg::AudioChunk::from_message(in.message);
    const auto mark = vita::audio::read_mark(in.message);
    Source& s = sources_[std::string(in.port) + ":" + in.message.header.source];
    // The robot's echo is heard as it plays; only what is spoken into the room waits.
    const bool hold = whole_utterances_ && in.port == "in" && !mark.utterance.empty();
    if (chunk.frames() > 0) {
      const float gain = in.port == "echo" ? echo_gain_ : gain_;
      if (!s.resampler || s.resampler->in_rate() != chunk.rate) s.resampler.emplace(chunk.rate, rate_, 1);
      std::vector<float> mono, out;
      vita::audio::downmix(chunk.samples.data(), chunk.frames(), chunk.channels, mono);
      s.resampler->process(mono.data(), mono.size(), out);
      auto& to = hold ? s.held : s.queue;
      for (float x : out) to.push_back(x * gain);
    }
    if (hold && mark.end) {
      s.queue.insert(s.queue.end(), s.held.begin(), s.held.end());
      s.held.clear();
    }
  }

  void on_timer(vita::Context& ctx, int) override {
    // Chunks due by now on the room's clock; ticks the scheduler skipped are made up.
    const std::int64_t due = (vita::steady_now_ns() - started_ns_) / period_ns_;
    for (; published_ < due; ++published_) publish_chunk(ctx);
  }

 private:
  struct Source {
    std::optional<vita::audio::Resampler> resampler;
    std::deque<float> queue;  // playing
    std::deque<float> held;   // an utterance waiting for its end mark (whole_utterances)
  };

  void publish_chunk(vita::Context& ctx) {
    vita::msg::AudioChunk chunk;
    chunk.rate = rate_;
    chunk.channels = 1;
    chunk.samples.resize(chunk_frames_);
    std::normal_distribution<double> noise(0.0, noise_sigma_ > 0 ? noise_sigma_ : 1.0);
    for (auto& x : chunk.samples) x = noise_sigma_ > 0 ? static_cast<float>(noise(gen_)) : 0.0f;
    for (auto& [name, s] : sources_) {
      const std::size_t n = std::min(chunk_frames_, s.queue.size());
      for (std::size_t i = 0; i < n; ++i) chunk.samples[i] += s.queue[i];
      s.queue.erase(s.queue.begin(), s.queue.begin() + static_cast<std::ptrdiff_t>(n));
    }
    ctx.publish("audio", chunk.to_message());
  }

  int rate_ = 16000, chunk_ms_ = 20;
  std::size_t chunk_frames_ = 320;
  double noise_sigma_ = 0.001, speedup_ = 1.0;
  float gain_ = 1.0f, echo_gain_ = 0.1f;
  bool whole_utterances_ = true;
  std::mt19937 gen_;
  std::map<std::string, Source> sources_;
  std::int64_t started_ns_ = 0, period_ns_ = 20'000'000, published_ = 0;
};

}  // namespace

VITA_PLUGIN(SimulatedMicrophone)
