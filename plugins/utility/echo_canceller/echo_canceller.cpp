// utility.echo_canceller: the microphone's audio without the robot's own voice. Between the
// microphone and everything that listens (detector.vad, the recogniser, the voice features),
// driven by what the robot's speaker played (actuator.speaker's `played`): the echo canceller
// of vita_audio/echo_canceller.hpp, fed with the played samples placed where the microphone's
// own clock says they were played.
//
// Alignment goes by the messages' stamps, as detector.vad's echo gate does: the microphone's
// chunks give its clock (chunk k's last sample was heard no earlier than its stamp, so the
// earliest of stamp - samples / rate over all chunks is when its sample 0 was heard), and a
// played chunk, which ends with the sample just played, is placed on that clock at its stamp.
// The chunks of a line follow on from each other, as a loudspeaker plays them, whatever the
// bus's jitter; the room's delay from there (the sound card, the air, the reverberation) is the
// filter's to learn. Audio heard while the robot speaks waits until the reference has come up
// to it, so that the filter is never fed a reference later than its echo.
#include <vita/vita.hpp>

#include <vita_audio/echo_canceller.hpp>
#include <vita_audio/echo_gate.hpp>
#include <vita_audio/played_position.hpp>
#include <vita_audio/resampler.hpp>
#include <vita_audio/sound_file.hpp>
#include <vita_audio/stream_marks.hpp>
#include <vita_audio/vad.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>

namespace {

class EchoCancellerNode final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("utility.echo_canceller", vita::Kind::utility,
                     "Acoustic echo canceller: the microphone's audio without the robot's voice from its loudspeaker");
    c.input("audio", "audio", "The microphone (any rate; channels are averaged)");
    c.input("reference", "audio", "The robot's audio as played, stamped as played (actuator.speaker's `played`)");
    c.optional_input("playback", "event",
                     "The speaker's playback_start / playback_end: while a line plays, the microphone's audio waits "
                     "for the reference");
    c.output("audio", "audio",
             "The microphone's chunks, mono, with the echo removed: same rate, sizes, stamps and marks, each with "
             "coupling_db: how loud the echo left in it is relative to what was played (detector.vad's gate)");
    c.output("reference", "audio",
             "The played audio as it came (detector.vad's `reference`: its gate behind the canceller)");
    c.param("filter_ms", vita::ParamType::number,
            "Echo path the filter covers: the delay from `played` to the microphone plus the room's tail")
        .def(vita::audio::EchoCancellerOptions{}.filter_ms)
        .range(20, 2000);
    c.param("delay_ms", vita::ParamType::number,
            "Known bulk delay from `played` to the microphone, skipped before the filter starts (it then covers "
            "filter_ms after it); 0: the filter covers the delay too")
        .def(0.0)
        .range(0, 2000);
    c.param("step", vita::ParamType::number, "Scale of the adapting filter's Kalman gains").def(1.0).range(0.01, 1);
    c.param("follow_delay_ms", vita::ParamType::number,
            "How far, each way, the filter follows a change of the echo path's delay (a line lined up a "
            "little later or earlier than the one before); 0: it does not")
        .def(2.0)
        .range(0, 20);
    c.param("block_ms", vita::ParamType::number,
            "Longest processing block (the largest block up to this that divides the chunks)")
        .def(10.0)
        .range(2, 40);
    c.param("suppress", vita::ParamType::boolean, "Suppress the echo the filter leaves (residual echo suppressor)")
        .def(true);
    c.param("suppress_db", vita::ParamType::number, "The most the suppressor attenuates (never under the room's noise)")
        .def(40.0)
        .range(0, 80);
    c.param("coupling_db", vita::ParamType::number,
            "Until the filter has converged: the loudest the echo can be at the microphone, relative to the "
            "played signal (a loud loudspeaker beside the microphone: +10)")
        .def(10.0)
        .range(-40, 30);
    c.param("overestimate", vita::ParamType::number, "Safety factor on the residual echo estimate of the suppressor")
        .def(6.0)
        .range(1, 100);
    c.param("tail_ms", vita::ParamType::number, "The suppressor watches this long past the filter's span")
        .def(200.0)
        .range(0, 2000);
    c.param("speedup", vita::ParamType::number,
            "How much faster than the wall clock the microphone's audio comes (a simulated room's speedup)")
        .def(1.0)
        .range(0.1, 100);
    c.param("trace", vita::ParamType::string,
            "A folder to write what the canceller did into, for checking a room: echo-trace.wav (microphone, "
            "aligned reference, output: three float channels) and echo-trace.csv (per block: levels, ERLE, "
            "gain); empty: none")
        .def(std::string());
    return c;
  }

  void configure(const vita::Params& p) override {
    opt_.filter_ms = p.get<double>("filter_ms");
    opt_.step = p.get<double>("step");
    opt_.follow_delay_ms = p.get<double>("follow_delay_ms");
    opt_.suppress = p.get<bool>("suppress");
    opt_.suppress_db = p.get<double>("suppress_db");
    opt_.coupling_db = p.get<double>("coupling_db");
    opt_.overestimate = p.get<double>("overestimate");
    opt_.tail_ms = p.get<double>("tail_ms");
    delay_ms_ = p.get<double>("delay_ms");
    block_ms_ = p.get<double>("block_ms");
    speedup_ = p.get<double>("speedup");
    trace_dir_ = p.get<std::string>("trace");
    vita::audio::EchoGateOptions g;
    g.window_ns = static_cast<std::int64_t>((opt_.filter_ms + delay_ms_) * 1e6 / speedup_);
    waits_gate_.emplace(g);
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "playback") {
      const auto e = vita::msg::Event::from_message(in.message);
      if (e.label == "playback_start") waits_gate_->playback_started(stamp_ns(in.message));
      if (e.label == "playback_end") waits_gate_->playback_ended(stamp_ns(in.message));
      release(ctx);
      return;
    }
    if (in.port == "reference") {
      take_reference(in.message);
      ctx.publish("reference", in.message);  // for the level gate behind, as it came
      release(ctx);
      return;
    }
    // The microphone: while the robot speaks, it waits for the reference of what it heard.
    if (!waits_.empty() || waits_gate_->reference_behind(stamp_ns(in.message))) {
      if (waits_.empty()) wait_timer_ = ctx.add_timer(std::chrono::milliseconds(10));
      waits_.emplace_back(vita::steady_now_ns(), in.message);
      return;
    }
    cancel(ctx, in.message);
  }

  void on_timer(vita::Context& ctx, int timer_id) override {
    if (timer_id == wait_timer_) release(ctx);
  }

  void stop(vita::Context& ctx) override {
    release(ctx, true);
    if (trace_wav_) trace_wav_->close();
  }

 private:
  static std::int64_t stamp_ns(const vita::Message& m) {
    return m.header.steady_ns > 0 ? m.header.steady_ns : vita::steady_now_ns();
  }

  // Microphone audio that waited, as far as the reference has come (all of it when `all`); a
  // speaker that paused (a TTS still synthesising) sends nothing, so audio goes on without the
  // reference once it has waited longer than the reference lately took to come, and 50 ms.
  void release(vita::Context& ctx, bool all = false) {
    const std::int64_t now = vita::steady_now_ns();
    const std::int64_t patience =
        std::min<std::int64_t>(50'000'000 + 2 * std::max<std::int64_t>(0, reference_lag_ns_), 2'000'000'000);
    while (!waits_.empty()) {
      auto& [arrived_ns, message] = waits_.front();
      if (!all && waits_gate_->reference_behind(stamp_ns(message)) && now - arrived_ns < patience) break;
      const vita::Message next = std::move(message);
      waits_.pop_front();
      cancel(ctx, next);
    }
    if (waits_.empty() && wait_timer_ >= 0) {
      ctx.cancel_timer(wait_timer_);
      wait_timer_ = -1;
    }
  }

  // The microphone's sample heard at `ns`, on its own clock.
  double mic_position(std::int64_t ns) const {
    return static_cast<double>(ns - mic_origin_ns_) * 1e-9 * speedup_ * rate_;
  }

  void take_reference(const vita::Message& message) {
    const auto chunk = vita::msg::AudioChunk::from_message(message);
    const std::int64_t stamp = stamp_ns(message);
    reference_lag_ns_ = vita::steady_now_ns() - stamp;
    if (chunk.frames() == 0) return;
    vita::audio::downmix(chunk.samples.data(), chunk.frames(), chunk.channels, mono_);
    waits_gate_->reference(stamp, mono_.data(), mono_.size());
    if (!aec_) return;  // the microphone's clock is not known yet: nothing heard to cancel
    if (!resampler_ || resampler_->in_rate() != chunk.rate) resampler_.emplace(chunk.rate, rate_, 1);
    resampled_.clear();
    resampler_->process(mono_.data(), mono_.size(), resampled_);
    const auto n = static_cast<std::int64_t>(resampled_.size());
    // A line's chunks follow on from each other, unless the speaker paused (vita_audio/
    // played_position.hpp); another line starts where its stamp says.
    const std::optional<std::int64_t> previous_end = placer_.end();
    const std::int64_t at =
        placer_.place(static_cast<std::int64_t>(std::llround(mic_position(stamp) + delay_ms_ * rate_ / 1000.0)), n,
                      vita::audio::read_mark(message).utterance);
    if (trace_csv_.is_open())
      trace_reference_ << static_cast<double>(stamp - mic_origin_ns_) * 1e-9 * speedup_ << ',' << n << ','
                       << static_cast<double>(at) / rate_ << ','
                       << (previous_end ? static_cast<double>(*previous_end) / rate_ : -1.0) << ','
                       << static_cast<double>(processed_) / rate_ << '\n'
                       << std::flush;
    for (std::int64_t i = 0; i < n; ++i) {
      const std::int64_t pos = at + i;
      if (pos < processed_) continue;  // its echo has been heard already: too late to cancel
      const auto offset = static_cast<std::size_t>(pos - processed_);
      if (reference_.size() <= offset) reference_.resize(offset + 1, 0.0f);
      reference_[offset] += resampled_[static_cast<std::size_t>(i)];
    }
  }

  void cancel(vita::Context& ctx, const vita::Message& message) {
    const auto chunk = vita::msg::AudioChunk::from_message(message);
    const std::size_t frames = chunk.frames();
    if (frames == 0) {
      ctx.publish("audio", vita::Message(message));
      return;
    }
    if (!aec_ || chunk.rate != rate_) start(chunk.rate, frames, message.header.source);
    // The microphone's clock: when its first sample was heard, from the first chunk. A chunk
    // is never heard later than its stamp, so a later one may say the clock started earlier;
    // the origin moves only when that is by more than 20 ms (the reference would come too
    // late for the filter), since every move shifts the reference against its echo and the
    // filter would have to learn the echo path anew: a constant error costs it nothing but a
    // few taps.
    const std::int64_t heard = stamp_ns(message);
    const auto origin =
        heard - static_cast<std::int64_t>(static_cast<double>(processed_ + static_cast<std::int64_t>(frames)) /
                                          (rate_ * speedup_) * 1e9);
    if (mic_origin_ns_ == std::numeric_limits<std::int64_t>::max() ||
        origin < mic_origin_ns_ - static_cast<std::int64_t>(20e6 / speedup_))
      mic_origin_ns_ = origin;

    vita::audio::downmix(chunk.samples.data(), frames, chunk.channels, mono_);
    const std::size_t b = aec_->block();
    if (reference_.size() < frames) reference_.resize(frames, 0.0f);
    std::vector<float> ref(b), raw(b);
    std::size_t i = 0;
    for (; i + b <= frames; i += b) {
      std::copy(reference_.begin(), reference_.begin() + static_cast<std::ptrdiff_t>(b), ref.begin());
      reference_.erase(reference_.begin(), reference_.begin() + static_cast<std::ptrdiff_t>(b));
      if (!trace_dir_.empty()) std::copy(&mono_[i], &mono_[i] + b, raw.begin());
      aec_->process(&mono_[i], ref.data(), &mono_[i]);
      if (!trace_dir_.empty()) trace(processed_ + static_cast<std::int64_t>(i), raw, ref, &mono_[i]);
    }
    // A chunk that is not whole blocks (a file's last) keeps its last samples as they are.
    reference_.erase(reference_.begin(), reference_.begin() + static_cast<std::ptrdiff_t>(frames - i));
    processed_ += static_cast<std::int64_t>(frames);

    vita::msg::AudioChunk out;
    out.rate = rate_;
    out.channels = 1;
    out.samples = mono_;
    vita::Message m = out.to_message();
    // The microphone's stamps and marks: what listens behind sees the microphone, cleaned.
    m.header.steady_ns = message.header.steady_ns;
    m.header.wall_ns = message.header.wall_ns;
    for (const auto& [key, value] : message.body.json().items())
      if (key != "samples" && key != "rate" && key != "channels") m.body.edit()[key] = value;
    // How loud the echo left in this chunk is, relative to what was played (echo_left_db: as
    // loud as the echo can be until the filter has converged), as the filter stood when it had
    // cleaned it. Put on the played chunks instead, it was the filter's state some 100 ms before
    // their echo was heard (the microphone comes later than the speaker's chunks): when a line's
    // sound cancelled worse, the gate behind learnt it too late, and the sound opened a barge-in.
    m.body.edit()["coupling_db"] = aec_->echo_left_db();
    ctx.publish("audio", m);
  }

  static double level_db(const float* x, std::size_t n) {
    double s = 0;
    for (std::size_t i = 0; i < n; ++i) s += static_cast<double>(x[i]) * x[i];
    return 10.0 * std::log10(s / static_cast<double>(std::max<std::size_t>(n, 1)) + 1e-12);
  }

  // One block of the trace: the three signals into the WAV, their levels and the canceller's
  // state into the CSV, flushed per block so that a session that crashes keeps it.
  void trace(std::int64_t sample, const std::vector<float>& heard, const std::vector<float>& ref, const float* out) {
    const std::size_t b = heard.size();
    if (!trace_wav_) {
      std::filesystem::create_directories(trace_dir_);
      trace_wav_.emplace(std::filesystem::path(trace_dir_) / "echo-trace.wav", rate_, 3,
                         vita::audio::SampleEncoding::float32);
      trace_csv_.open(std::filesystem::path(trace_dir_) / "echo-trace.csv");
      if (!trace_csv_)
        throw std::runtime_error("trace: cannot write " +
                                 (std::filesystem::path(trace_dir_) / "echo-trace.csv").string());
      trace_reference_.open(std::filesystem::path(trace_dir_) / "echo-reference.csv");
      trace_reference_ << "stamp_s,frames,at_s,previous_end_s,processed_s\n";
      trace_csv_ << "t_s,mic_db,reference_db,out_db,erle_db,echo_gain_db,gain_db,converged,reference_active,"
                    "foreground_updates,background_resets,delay_shifts\n";
    }
    std::vector<float> frame(3 * b);
    for (std::size_t k = 0; k < b; ++k) {
      frame[3 * k] = heard[k];
      frame[3 * k + 1] = ref[k];
      frame[3 * k + 2] = out[k];
    }
    trace_wav_->write(frame.data(), b);
    const auto& st = aec_->state();
    trace_csv_ << static_cast<double>(sample) / rate_ << ',' << level_db(heard.data(), b) << ','
               << level_db(ref.data(), b) << ',' << level_db(out, b) << ',' << st.erle_db << ',' << st.echo_gain_db
               << ',' << st.gain_db << ',' << st.converged << ',' << st.reference_active << ',' << st.foreground_updates
               << ',' << st.background_resets << ',' << st.delay_shifts << '\n'
               << std::flush;
  }

  void start(int rate, std::size_t frames, const std::string& source) {
    const auto most = static_cast<std::size_t>(std::lround(block_ms_ * rate / 1000.0));
    const std::size_t block = vita::audio::echo_block_for(frames, most, std::max<std::size_t>(1, most / 4));
    if (block == 0)
      throw std::runtime_error("audio from " + source + ": chunks of " + std::to_string(frames) +
                               " frames have no block of at most block_ms (" + std::to_string(block_ms_) +
                               " ms) that divides them and factors into 2, 3 and 5; set the microphone's chunk_ms "
                               "to 10, 20 or 30");
    rate_ = rate;
    aec_.emplace(rate, block, opt_);
    resampler_.reset();
    reference_.clear();
    placer_ = vita::audio::PlayedPlacer(rate);
    processed_ = 0;
    mic_origin_ns_ = std::numeric_limits<std::int64_t>::max();
  }

  vita::audio::EchoCancellerOptions opt_;
  double delay_ms_ = 0, block_ms_ = 10, speedup_ = 1;
  int rate_ = 0;
  std::string trace_dir_;
  std::optional<vita::audio::SoundFileWriter> trace_wav_;
  std::ofstream trace_csv_, trace_reference_;
  std::optional<vita::audio::EchoCanceller> aec_;
  std::optional<vita::audio::Resampler> resampler_;
  std::optional<vita::audio::EchoGate> waits_gate_;  // its reference_behind() alone: when audio must wait
  std::deque<float> reference_;                      // the aligned reference from microphone sample processed_ on
  vita::audio::PlayedPlacer placer_;                 // where each played chunk goes on the microphone's clock
  std::int64_t processed_ = 0, mic_origin_ns_ = std::numeric_limits<std::int64_t>::max();
  std::int64_t reference_lag_ns_ = 0;
  std::vector<float> mono_, resampled_;
  std::deque<std::pair<std::int64_t, vita::Message>> waits_;
  int wait_timer_ = -1;
};

}  // namespace

VITA_PLUGIN(EchoCancellerNode)
