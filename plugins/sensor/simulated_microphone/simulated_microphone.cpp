// sensor.simulated_microphone: a microphone in a simulated room. It delivers audio as a live
// microphone does, one chunk per chunk duration, made of the room's noise plus whatever sound
// is played into the room on `in` (a simulated coachee's synthesised voice) and, on `echo`, the
// robot's own voice as its speaker plays it, as the room carries it back: later (the sound
// card's buffers and the air), at another level, with the room's reverberation. A headless
// voice session thus hears silence between answers, which end-of-turn detection needs, and runs
// without a sound card.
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

#include <vita_audio/played_position.hpp>
#include <vita_audio/resampler.hpp>
#include <vita_audio/stream_marks.hpp>
#include <vita_audio/vad.hpp>

#include <array>
#include <cmath>
#include <deque>
#include <map>
#include <optional>
#include <random>

namespace {

// The room's reverberation of the robot's voice: Schroeder's reverberator, four parallel
// feedback combs (their delays mutually prime-ish, 30-44 ms, so their echoes do not line up)
// and two all-passes that smear each echo into many. Each comb's feedback loses 60 dB in rt60,
// so the tail decays as a room's does; the output is scaled so that its energy, for a
// noise-like input, is `level_db` below the direct sound. A few operations per sample, where
// convolving with a measured room response would take thousands.
class Reverb {
 public:
  Reverb(int rate, double rt60_s, double level_db) {
    if (rt60_s <= 0) return;
    constexpr std::array<double, 4> comb_s = {0.0297, 0.0371, 0.0411, 0.0437};
    constexpr std::array<double, 2> allpass_s = {0.0050, 0.0017};
    double energy = 0;
    for (std::size_t i = 0; i < comb_s.size(); ++i) {
      const double g = std::pow(10.0, -3.0 * comb_s[i] / rt60_s);
      combs_[i] = Line(static_cast<std::size_t>(std::lround(comb_s[i] * rate)), g);
      energy += 1.0 / (1.0 - g * g);  // the comb's impulse response: 1, g, g^2, ...
    }
    for (std::size_t i = 0; i < allpass_s.size(); ++i)
      allpasses_[i] = Line(static_cast<std::size_t>(std::lround(allpass_s[i] * rate)), 0.7);
    scale_ = std::pow(10.0, level_db / 20.0) / std::sqrt(energy);
    on_ = true;
  }

  // The reverberation (without the direct sound) of the next input sample.
  float process(float x) {
    if (!on_) return 0.0f;
    double sum = 0;
    for (auto& c : combs_) {
      const double y = c.read();  // x delayed by the comb's length, plus its feedback
      c.write(x + c.gain * y);
      sum += y;
    }
    for (auto& a : allpasses_) {
      const double delayed = a.read();
      const double v = sum + a.gain * delayed;
      a.write(v);
      sum = delayed - a.gain * v;
    }
    return static_cast<float>(scale_ * sum);
  }

 private:
  struct Line {
    Line() = default;
    Line(std::size_t length, double g) : buffer(std::max<std::size_t>(length, 1), 0.0), gain(g) {}
    double read() const { return buffer[at]; }
    void write(double v) {
      buffer[at] = v;
      at = (at + 1) % buffer.size();
    }
    std::vector<double> buffer = std::vector<double>(1, 0.0);
    std::size_t at = 0;
    double gain = 0;
  };
  std::array<Line, 4> combs_;
  std::array<Line, 2> allpasses_;
  double scale_ = 0;
  bool on_ = false;
};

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
    c.param("echo_delay_ms", vita::ParamType::number,
            "How long after the speaker's `played` the robot's voice reaches the microphone: the sound card's "
            "buffer, the sound server, the air")
        .def(120.0)
        .range(0, 2000);
    c.param("echo_rt60_ms", vita::ParamType::number,
            "Reverberation time of the room (60 dB of decay) for the robot's voice; 0: no reverberation")
        .def(400.0)
        .range(0, 5000);
    c.param("echo_reverb_db", vita::ParamType::number,
            "Energy of the reverberation of the robot's voice relative to its direct sound at the microphone")
        .def(-10.0)
        .range(-60, 20);
    c.param("speedup", vita::ParamType::number, "How much faster than the wall clock the room's time runs")
        .def(1.0)
        .range(0.1, 100);
    c.param("seed", vita::ParamType::integer, "Seed of the noise").def(1).at_least(0);
    c.param("latency_ms", vita::ParamType::number,
            "How long after its last sample was heard a chunk is published, on the wall clock (a capture "
            "buffer); its stamp stays when it was heard. The robot's voice that comes up to this late is still "
            "heard where its stamp says")
        .def(0.0)
        .range(0, 2000);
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
    echo_delay_frames_ = std::llround(p.get<double>("echo_delay_ms") * rate_ / 1000.0);
    reverb_.emplace(rate_, p.get<double>("echo_rt60_ms") / 1000.0, p.get<double>("echo_reverb_db"));
    speedup_ = p.get<double>("speedup");
    gen_.seed(static_cast<std::mt19937::result_type>(p.get<long long>("seed")));
    whole_utterances_ = p.get<bool>("whole_utterances");
    latency_ns_ = static_cast<std::int64_t>(p.get<double>("latency_ms") * 1e6);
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
    if (in.port == "echo") {
      // Dated when the speaker played it, not when this node got to it: behind a consumer
      // that blocks the room's output, the echo would come later and later.
      const std::int64_t played_ns =
          in.message.header.steady_ns > 0 ? in.message.header.steady_ns : vita::steady_now_ns();
      if (chunk.frames() > 0) echo(s, chunk, played_ns, mark.utterance);
      return;
    }
    // What is spoken into the room waits for its end mark; the robot's echo is heard as it plays.
    const bool hold = whole_utterances_ && !mark.utterance.empty();
    if (chunk.frames() > 0) {
      auto& to = hold ? s.held : s.queue;
      for (float x : resample(s, chunk)) to.push_back(x * gain_);
    }
    if (hold && mark.end) {
      s.queue.insert(s.queue.end(), s.held.begin(), s.held.end());
      s.held.clear();
    }
  }

  void on_timer(vita::Context& ctx, int) override {
    // Chunks heard by `latency_ms` ago on the room's clock; ticks the scheduler skipped are
    // made up.
    const std::int64_t heard_by = vita::steady_now_ns() - latency_ns_ - started_ns_;
    const std::int64_t due = heard_by > 0 ? heard_by / period_ns_ : 0;
    for (; published_ < due; ++published_) publish_chunk(ctx);
  }

  void stop(vita::Context& ctx) override {
    if (late_echo_chunks_ > 0)
      ctx.log().warn(
          "{} chunks of the robot's voice came after the room had published where they belonged, the first at "
          "{:.2f} s, up to {:.1f} ms late (at {:.2f} s; room time), and were heard that much later than a room would "
          "have (raise latency_ms)",
          late_echo_chunks_, static_cast<double>(first_late_echo_at_) / rate_,
          static_cast<double>(late_echo_frames_) * 1e3 / rate_, static_cast<double>(most_late_echo_at_) / rate_);
  }

 private:
  struct Source {
    std::optional<vita::audio::Resampler> resampler;
    std::deque<float> queue;                        // playing
    std::deque<float> held;                         // an utterance waiting for its end mark (whole_utterances)
    std::optional<vita::audio::PlayedPlacer> echo;  // `echo`: where its chunks go on the room's clock
  };

  std::vector<float> resample(Source& s, const vita::msg::AudioChunk& chunk) {
    if (!s.resampler || s.resampler->in_rate() != chunk.rate) s.resampler.emplace(chunk.rate, rate_, 1);
    std::vector<float> mono, out;
    vita::audio::downmix(chunk.samples.data(), chunk.frames(), chunk.channels, mono);
    s.resampler->process(mono.data(), mono.size(), out);
    return out;
  }

  // The speaker publishes `played` as it plays (a chunk ends with the sample just played), so
  // the chunk's last sample reaches the microphone echo_delay_ms after `played_ns`, on the
  // room's clock. The chunks of a line follow on from each other as a loudspeaker plays them,
  // unless the speaker paused; another line goes where its stamp says (vita_audio/
  // played_position.hpp, the rule the echo canceller places them by too).
  void echo(Source& s, const vita::msg::AudioChunk& chunk, std::int64_t played_ns, const std::string& line) {
    const std::vector<float> out = resample(s, chunk);
    const auto n = static_cast<std::int64_t>(out.size());
    const auto played =
        static_cast<std::int64_t>(static_cast<double>(played_ns - started_ns_) * 1e-9 * speedup_ * rate_);
    if (!s.echo) s.echo.emplace(rate_);
    std::int64_t at = s.echo->place(played + echo_delay_frames_, n, line);
    const std::int64_t next = published_ * static_cast<std::int64_t>(chunk_frames_);  // echo_.front()'s sample
    // What was played before the room began listening is not heard.
    const std::int64_t unheard = std::clamp<std::int64_t>(-at, 0, n);
    if (unheard == n) return;
    at += unheard;
    if (at < next) {
      // Its place is already published: a room cannot play into its past, so it goes on from now.
      if (late_echo_chunks_++ == 0) first_late_echo_at_ = at;
      if (next - at > late_echo_frames_) {
        late_echo_frames_ = next - at;
        most_late_echo_at_ = at;
      }
      at = next;
    }
    const auto offset = static_cast<std::size_t>(at - next);
    const auto heard = static_cast<std::size_t>(n - unheard);
    if (echo_.size() < offset + heard) echo_.resize(offset + heard, 0.0f);
    for (std::size_t i = 0; i < heard; ++i)
      echo_[offset + i] += out[static_cast<std::size_t>(unheard) + i] * echo_gain_;
    s.echo->moved(at + static_cast<std::int64_t>(heard));
  }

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
    // The robot's voice: its direct sound and the room's reverberation of it, which rings on
    // after the line (the reverberator runs on the silence too).
    for (std::size_t i = 0; i < chunk_frames_; ++i) {
      float direct = 0.0f;
      if (!echo_.empty()) {
        direct = echo_.front();
        echo_.pop_front();
      }
      chunk.samples[i] += direct + reverb_->process(direct);
    }
    // Stamped when its last sample was heard, however much later it is published.
    vita::Message m = chunk.to_message();
    m.header.steady_ns = started_ns_ + (published_ + 1) * period_ns_;
    m.header.wall_ns = vita::wall_now_ns() - (vita::steady_now_ns() - m.header.steady_ns);
    ctx.publish("audio", m);
  }

  int rate_ = 16000, chunk_ms_ = 20;
  std::size_t chunk_frames_ = 320;
  double noise_sigma_ = 0.001, speedup_ = 1.0;
  float gain_ = 1.0f, echo_gain_ = 0.1f;
  std::int64_t echo_delay_frames_ = 0;
  std::deque<float> echo_;  // the robot's direct sound, from the next sample to be published on
  std::optional<Reverb> reverb_;
  bool whole_utterances_ = true;
  std::mt19937 gen_;
  std::map<std::string, Source> sources_;
  std::int64_t started_ns_ = 0, period_ns_ = 20'000'000, published_ = 0, latency_ns_ = 0;
  std::int64_t late_echo_chunks_ = 0, late_echo_frames_ = 0;     // the robot's voice heard later than played
  std::int64_t first_late_echo_at_ = 0, most_late_echo_at_ = 0;  // where the first and the most late belonged
};

}  // namespace

VITA_PLUGIN(SimulatedMicrophone)
