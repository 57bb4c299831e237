// detector.vad: voice activity and end of turn from the coachee's audio.
//
// Voice activity per frame (vita_audio/vad.hpp): energy above an adaptive noise floor (the
// minimum of the last seconds), enough of it in the speech band, onset and hang-over.
// speech_start / speech_end go out on `events`.
//
// The end of turn lives here rather than in a node of its own because its silence threshold is
// counted in audio time, which only the node that reads the audio knows: a separate node would
// see events at the wall-clock moment they arrive, which is wrong whenever audio comes faster
// than real time (files, replays, tests), and would need a message per frame to know that
// silence is still going on. The turn logic itself is vita_audio/turn.hpp, tested on its own.
#include <vita/vita.hpp>

#include <vita_audio/echo_gate.hpp>
#include <vita_audio/stream_marks.hpp>
#include <vita_audio/turn.hpp>
#include <vita_audio/vad.hpp>

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <deque>
#include <optional>

namespace {

class Vad final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.vad", vita::Kind::detector,
                     "Voice activity (energy, speech-band ratio, hang-over, adaptive floor) and end of turn");
    c.input("audio", "audio", "The coachee's audio (any rate >= 8 kHz; channels are averaged)");
    c.optional_input("text", "text",
                     "Transcripts of the coachee's speech: the turn's text and the mid-sentence rule; a final with "
                     "end: true (the recogniser's end of stream) ends a wait for words at once");
    c.optional_input("spoken", "event", "The robot finished a line: the silence before an answer starts here");
    c.optional_input("playback", "event",
                     "The speaker's playback_start / playback_end: the robot is speaking (barge-in; the echo gate "
                     "without a reference)");
    c.optional_input("reference", "audio", "The robot's audio as played (actuator.speaker's `played`): the echo gate");
    c.output("events", "event",
             "speech_start {t_s} and speech_end {t_s, start_s, duration_s}, stream seconds; settled {t_s} while speech "
             "is open (no event to come is dated before t_s) and settled {t_s, end: true} after the audio's end mark");
    c.output("end_of_turn", "event",
             "end_of_turn, data {text, speech_s, silence_s, measured: \"audio\", start_s, end_s, segments, "
             "mid_sentence}; end_of_input after the audio's end mark");
    c.output("frames", "features", "Per frame: energy_db, floor_db, band_ratio, speech, gate_db (with publish_frames)");
    c.output("barge_in", "event",
             "barge_in when the coachee starts speaking while the robot is saying a line, data {t_s (onset), "
             "detected_s, gate_db, coupling_db}: wire it to the speaker's `control`");
    c.param("frame_ms", vita::ParamType::integer, "Analysis frame").def(20).range(10, 30);
    c.param("band_low_hz", vita::ParamType::number, "Lower edge of the speech band").def(80.0).range(20, 1000);
    c.param("band_high_hz", vita::ParamType::number, "Upper edge of the speech band (at most 0.45 x rate is used)")
        .def(4000.0)
        .range(1000, 20000);
    c.param("min_band_ratio", vita::ParamType::number, "Share of a speech frame's energy in the band")
        .def(0.35)
        .range(0, 1);
    c.param("margin_db", vita::ParamType::number, "How far above the noise floor speech is").def(10.0).range(1, 40);
    c.param("min_energy_db", vita::ParamType::number, "dBFS below which a frame is never speech")
        .def(-55.0)
        .range(-100, 0);
    c.param("onset_ms", vita::ParamType::integer, "Speech frames in a row before speech starts")
        .def(60)
        .range(10, 1000);
    c.param("hangover_ms", vita::ParamType::integer, "Silence after speech before speech ends").def(300).range(0, 3000);
    c.param("floor_window_s", vita::ParamType::number, "The noise floor is the quietest frame of this window")
        .def(3.0)
        .range(0.2, 60);
    c.param("end_of_turn_silence_ms", vita::ParamType::integer,
            "Silence after speech that ends the turn (0: no end-of-turn events)")
        .def(1000)
        .range(0, 10000);
    c.param("mid_sentence_silence_ms", vita::ParamType::integer,
            "The silence needed instead when the transcript stops in mid-sentence")
        .def(2000)
        .range(0, 20000);
    c.param("min_turn_speech_ms", vita::ParamType::integer, "A turn with less speech is dropped (coughs, clicks)")
        .def(250)
        .range(0, 10000);
    c.param("wait_for_transcript_ms", vita::ParamType::integer,
            "With a recogniser on `text`: how long (wall clock) a turn may wait for its last segment's final "
            "transcript (0: do not wait)")
        .def(0)
        .range(0, 60000);
    c.param("end_of_input_at_end", vita::ParamType::boolean,
            "At the audio's end mark, end the open turn and publish end_of_input (as sensor.console at EOF)")
        .def(true);
    c.param("settled_interval_ms", vita::ParamType::integer,
            "While speech is open, a `settled` mark on `events` each time the settled stream time has moved on by "
            "this much: how far a recogniser may decode the open segment (0: no marks while speaking)")
        .def(100)
        .range(0, 10000);
    c.param("publish_frames", vita::ParamType::boolean, "Publish every frame's measurements on `frames`").def(false);
    c.param("barge_in", vita::ParamType::boolean,
            "Publish barge_in when speech starts while the robot is saying a line")
        .def(true);
    c.param("echo_gate", vita::ParamType::boolean,
            "While the robot can be heard, speech must be louder than its echo (see README)")
        .def(true);
    c.param("echo_gain_db", vita::ParamType::number,
            "How loud the robot's echo is at the microphone relative to the played signal (measure it: README)")
        .def(-10.0)
        .range(-60, 20);
    c.param("echo_margin_db", vita::ParamType::number, "How far above the echo speech must be").def(6.0).range(0, 40);
    c.param("canceller_onset_ms", vita::ParamType::integer,
            "Behind an echo canceller (chunks with coupling_db), while the robot can be heard: speech frames over the "
            "gate in a row before speech starts (see README)")
        .def(120)
        .range(10, 1000);
    c.param("echo_window_ms", vita::ParamType::integer,
            "The played audio's loudest frame over this window sets the gate (covers the speaker-to-microphone delay)")
        .def(300)
        .range(10, 5000);
    c.param("playback_margin_db", vita::ParamType::number,
            "Without `reference`: extra margin above the noise floor while the robot plays")
        .def(20.0)
        .range(0, 60);
    c.param("echo_tail_ms", vita::ParamType::integer,
            "Without `reference`: the gate stays this long after playback_end")
        .def(300)
        .range(0, 5000);
    return c;
  }

  void configure(const vita::Params& p) override {
    opt_.frame_ms = static_cast<int>(p.get<long long>("frame_ms"));
    opt_.band_low_hz = p.get<double>("band_low_hz");
    opt_.band_high_hz = p.get<double>("band_high_hz");
    if (opt_.band_low_hz >= opt_.band_high_hz) {
      throw vita::ConfigError("band_low_hz", "band_low_hz (" + std::to_string(opt_.band_low_hz) +
                                                 ") must be below band_high_hz (" + std::to_string(opt_.band_high_hz) +
                                                 ")");
    }
    opt_.min_band_ratio = p.get<double>("min_band_ratio");
    opt_.margin_db = p.get<double>("margin_db");
    opt_.min_energy_db = p.get<double>("min_energy_db");
    opt_.onset_ms = static_cast<int>(p.get<long long>("onset_ms"));
    opt_.hangover_ms = static_cast<int>(p.get<long long>("hangover_ms"));
    opt_.floor_window_s = p.get<double>("floor_window_s");
    turn_opt_.silence_s = static_cast<double>(p.get<long long>("end_of_turn_silence_ms")) / 1000.0;
    turn_opt_.mid_sentence_silence_s =
        std::max(turn_opt_.silence_s, static_cast<double>(p.get<long long>("mid_sentence_silence_ms")) / 1000.0);
    turn_opt_.min_speech_s = static_cast<double>(p.get<long long>("min_turn_speech_ms")) / 1000.0;
    wait_for_transcript_ = std::chrono::milliseconds(p.get<long long>("wait_for_transcript_ms"));
    turn_opt_.await_transcript = wait_for_transcript_.count() > 0;
    end_of_turns_ = turn_opt_.silence_s > 0;
    end_of_input_ = p.get<bool>("end_of_input_at_end");
    publish_frames_ = p.get<bool>("publish_frames");
    settled_interval_s_ = static_cast<double>(p.get<long long>("settled_interval_ms")) / 1000.0;
    turns_.emplace(turn_opt_);
    barge_in_ = p.get<bool>("barge_in");
    echo_gate_on_ = p.get<bool>("echo_gate");
    vita::audio::EchoGateOptions eg;
    eg.coupling_db = p.get<double>("echo_gain_db");
    eg.margin_db = p.get<double>("echo_margin_db");
    eg.window_ns = p.get<long long>("echo_window_ms") * 1'000'000;
    canceller_onset_ms_ = static_cast<int>(p.get<long long>("canceller_onset_ms"));
    eg.playback_margin_db = p.get<double>("playback_margin_db");
    eg.tail_ns = p.get<long long>("echo_tail_ms") * 1'000'000;
    echo_.emplace(eg);
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "text") {
      const auto text = vita::msg::Text::from_message(in.message);
      if (!text.is_final) {
        turns_->partial(text.text);
        return;
      }
      // A recogniser dates its transcripts in stream time; a script or keyboard does not.
      const double end_s = text.end_ns > 0 ? static_cast<double>(text.end_ns) / 1e9 : -1.0;
      turns_->transcript(text.text, end_s);
      // The recogniser's end mark: it has ended every segment at the audio's end, so no
      // other words are coming for the turn, whatever they cover.
      const auto mark = vita::audio::read_mark(in.message);
      if (mark.end && mark.utterance.empty()) {
        recogniser_ended_ = true;
        turns_->stop_waiting();
      }
      if (holding_ && !turns_->waiting_for_transcript(now_s())) release(ctx);
      return;
    }
    if (in.port == "spoken") {
      turns_->robot_done(now_s());
      return;
    }
    // The echo gate works on the stamps of the messages (when the speaker played, when the
    // microphone heard), not on when this node gets to them: the reference's many small
    // chunks can queue up here behind the microphone's on a busy machine.
    if (in.port == "playback") {
      const auto e = vita::msg::Event::from_message(in.message);
      if (e.label == "playback_start") echo_->playback_started(stamp_ns(in.message));
      if (e.label == "playback_end") echo_->playback_ended(stamp_ns(in.message));
      release_echo_waits(ctx);
      return;
    }
    if (in.port == "reference") {
      const auto chunk = vita::msg::AudioChunk::from_message(in.message);
      vita::audio::downmix(chunk.samples.data(), chunk.frames(), chunk.channels, reference_mono_);
      echo_->reference(stamp_ns(in.message), reference_mono_.data(), reference_mono_.size());
      reference_lag_ns_ = vita::steady_now_ns() - stamp_ns(in.message);
      release_echo_waits(ctx);
      return;
    }
    // Audio heard while the robot speaks waits until the reference has come up to it, so
    // that the gate knows what had been played when it was heard.
    if (!echo_waits_.empty() || echo_->reference_behind(stamp_ns(in.message))) {
      if (echo_waits_.empty()) echo_wait_timer_ = ctx.add_timer(std::chrono::milliseconds(10));
      echo_waits_.emplace_back(vita::steady_now_ns(), in.message);
      return;
    }
    take_audio(ctx, in.message);
  }

  void on_timer(vita::Context& ctx, int timer_id) override {
    if (timer_id == echo_wait_timer_) {
      release_echo_waits(ctx);
      return;
    }
    if (!holding_ || timer_id != hold_timer_) return;
    ctx.log().warn("no final transcript {} ms after the end of speech at {:.2f} s; the turn ends without it",
                   wait_for_transcript_.count(), now_s());
    turns_->stop_waiting();
    release(ctx);
  }

  // The pipeline stops: speech still open ends where it is, and so does an open turn.
  void stop(vita::Context& ctx) override {
    release_echo_waits(ctx, true);
    if (holding_) {
      // In a cycle (recogniser <-> VAD) the runtime stops the node listed first first: list the
      // recogniser before detector.vad, or end the run on end_of_input (see the README).
      ctx.log().warn("stopped while the turn ending at {:.2f} s waited for its transcript; it ends without", now_s());
    }
    while (holding_) {
      turns_->stop_waiting();
      release(ctx);
    }
    if (ended_) return;
    flush_vad(ctx);
    if (end_of_turns_) {
      if (auto turn = turns_->finish(now_s())) publish_turn(ctx, *turn);
    }
  }

 private:
  static std::int64_t stamp_ns(const vita::Message& m) {
    return m.header.steady_ns > 0 ? m.header.steady_ns : vita::steady_now_ns();
  }

  // While a turn waits for its transcript the audio after it waits too, so that the turn is
  // decided at the same point of the stream however fast the audio comes.
  void take_audio(vita::Context& ctx, const vita::Message& message) {
    if (holding_) {
      held_.push_back(message);
      return;
    }
    process_audio(ctx, message);
  }

  // The audio that waited for the reference, as far as the reference has come (all of it when
  // `all`). The speaker may also have paused (a TTS still synthesising its next sentence), so
  // audio goes on without the reference once it has waited longer than the reference has
  // lately taken to come, and a margin: on a quiet machine 50 ms, on a busy one more.
  void release_echo_waits(vita::Context& ctx, bool all = false) {
    if (echo_waits_.empty()) return;
    const std::int64_t now = vita::steady_now_ns();
    const std::int64_t patience =
        std::min<std::int64_t>(50'000'000 + 2 * std::max<std::int64_t>(0, reference_lag_ns_), 2'000'000'000);
    while (!echo_waits_.empty()) {
      auto& [arrived_ns, message] = echo_waits_.front();
      if (!all && echo_->reference_behind(stamp_ns(message)) && now - arrived_ns < patience) break;
      const vita::Message next = std::move(message);
      echo_waits_.pop_front();
      take_audio(ctx, next);
    }
    if (echo_waits_.empty() && echo_wait_timer_ >= 0) {
      ctx.cancel_timer(echo_wait_timer_);
      echo_wait_timer_ = -1;
    }
  }

  void process_audio(vita::Context& ctx, const vita::Message& message) {
    if (ended_) return;  // audio after the end mark (a looping source restarted, say) is ignored
    const auto chunk = vita::msg::AudioChunk::from_message(message);
    const auto mark = vita::audio::read_mark(message);
    heard_ns_ = stamp_ns(message);
    if (chunk.frames() > 0) {
      if (!vad_ || vad_->rate() != chunk.rate) {
        if (vad_) {
          flush_vad(ctx);
          offset_s_ += vad_->now_s();
        }
        try {
          vad_.emplace(chunk.rate, opt_);
        } catch (const std::exception& e) {
          throw std::runtime_error(std::string("audio from ") + message.header.source + ": " + e.what());
        }
      }
      vita::audio::downmix(chunk.samples.data(), chunk.frames(), chunk.channels, mono_);
      frames_.clear();
      events_.clear();
      // The gate is set per chunk from what the robot had played lately when it was heard. An
      // echo canceller in front (utility.echo_canceller's `audio`) says with each chunk how loud
      // the echo it left in it is: that coupling, not echo_gain_db, sets the gate, and speech
      // over it must outlast the canceller's short bursts (canceller_onset_ms). opt_ keeps the
      // onset for a detector made anew at another rate.
      const nlohmann::json& body = message.body.json();
      if (auto it = body.find("coupling_db"); it != body.end() && it->is_number()) {
        echo_->coupling(it->get<double>());
        if (opt_.gated_onset_ms != canceller_onset_ms_)
          vad_->set_gated_onset_ms(opt_.gated_onset_ms = canceller_onset_ms_);
      }
      if (echo_gate_on_) vad_->set_gate_db(echo_->gate_db(heard_ns_, vad_->floor_db()));
      vad_->process(mono_.data(), mono_.size(), &frames_, events_);
      for (const auto& e : events_) handle(ctx, e);
      publish_settled(ctx);
      if (publish_frames_)
        for (const auto& f : frames_) publish_frame(ctx, f);
      if (end_of_turns_) {
        if (auto turn = turns_->advance(now_s())) {
          publish_turn(ctx, *turn);
        } else if (!turns_->turn_open()) {
          barged_in_turn_ = false;  // the speech that barged in was too short to be a turn
        } else if (turns_->waiting_for_transcript(now_s())) {
          hold(ctx);
          if (!mark.end) return;
        }
      }
    }
    // An end mark naming an utterance ends only that line (a TTS stream goes on); without one
    // it ends the stream.
    if (mark.end && mark.utterance.empty() && end_of_input_) {
      if (holding_) {
        // The stream ends while the last turn waits for its words: the end follows the turn.
        end_after_release_ = true;
        return;
      }
      end_stream(ctx);
    }
  }

  void end_stream(vita::Context& ctx) {
    if (!flushed_) {
      flush_vad(ctx);
      flushed_ = true;
      // After the last speech_end: a recogniser waiting at the audio's end may end its segments.
      // Before any wait for their words, which would otherwise never come.
      publish_mark(ctx, now_s(), true);
    }
    // Speech that ran to the end of the audio still gets its words before the turn ends.
    if (end_of_turns_ && turns_->transcript_pending() && !recogniser_ended_) {
      if (!holding_) hold(ctx);
      end_after_release_ = true;
      return;
    }
    ended_ = true;
    if (end_of_turns_) {
      if (auto turn = turns_->finish(now_s())) publish_turn(ctx, *turn);
    }
    vita::msg::Event end;
    end.label = "end_of_input";
    end.data = {{"reason", "end of audio"}, {"t_s", now_s()}};
    ctx.publish("end_of_turn", end.to_message());
  }

  void hold(vita::Context& ctx) {
    holding_ = true;
    hold_timer_ = ctx.add_timer(wait_for_transcript_);
  }

  // The transcript came (or will not): decide the turn, then go on with the audio held back.
  void release(vita::Context& ctx) {
    holding_ = false;
    ctx.cancel_timer(hold_timer_);
    if (auto turn = turns_->advance(now_s())) publish_turn(ctx, *turn);
    if (end_after_release_) {
      end_after_release_ = false;
      end_stream(ctx);  // may wait again, for the words of speech the end of the audio cut off
      if (holding_) return;
    }
    while (!held_.empty() && !holding_) {
      const vita::Message next = std::move(held_.front());
      held_.pop_front();
      process_audio(ctx, next);
    }
  }

  double now_s() const { return offset_s_ + (vad_ ? vad_->now_s() : 0.0); }

  // In speech, how far the open segment is settled, at most every settled_interval_ms of stream
  // time (a recogniser decodes in 100 ms steps; a mark per chunk would only load the bus).
  // Outside speech no recogniser has an open segment, so no marks are needed.
  void publish_settled(vita::Context& ctx) {
    if (settled_interval_s_ <= 0 || !vad_ || !vad_->in_speech()) return;
    const double settled = offset_s_ + vad_->settled_s();
    if (settled < last_mark_s_ + settled_interval_s_) return;
    publish_mark(ctx, settled, false);
  }

  void publish_mark(vita::Context& ctx, double t_s, bool end) {
    vita::msg::Event mark;
    mark.label = "settled";
    mark.data = {{"t_s", t_s}};
    if (end) mark.data["end"] = true;
    last_mark_s_ = t_s;
    ctx.publish("events", mark.to_message());
  }

  void flush_vad(vita::Context& ctx) {
    if (!vad_) return;
    events_.clear();
    vad_->finish(events_);
    for (const auto& e : events_) handle(ctx, e);
  }

  void handle(vita::Context& ctx, const vita::audio::VadEvent& e) {
    // Event times from the current detector are relative to its own start.
    const double base = offset_s_;
    vita::msg::Event out;
    if (e.type == vita::audio::VadEvent::Type::speech_start) {
      out.label = "speech_start";
      out.data = {{"t_s", base + e.t_s}};
      turns_->speech_start(base + e.t_s);
      if (barge_in_ && echo_->robot_speaking(heard_ns_)) publish_barge_in(ctx, base + e.t_s);
    } else {
      out.label = "speech_end";
      out.data = {{"t_s", base + e.t_s}, {"start_s", base + e.start_s}, {"duration_s", e.duration_s}};
      turns_->speech_end(base + e.t_s, e.duration_s);
    }
    ctx.publish("events", out.to_message());
  }

  // The coachee started speaking over the robot: the speaker stops (or ducks), and the turn
  // that this speech opens is marked as a barge-in.
  void publish_barge_in(vita::Context& ctx, double onset_s) {
    barged_in_turn_ = true;
    vita::msg::Event e;
    e.label = "barge_in";
    e.data = {{"t_s", onset_s},
              {"detected_s", now_s()},
              {"gate_db", vad_->gate_db()},
              {"coupling_db", echo_->coupling_db()},
              {"reference", echo_->has_reference()}};
    ctx.publish("barge_in", e.to_message());
    ctx.log().info("barge-in: speech from {:.2f} s while the robot speaks", onset_s);
  }

  void publish_frame(vita::Context& ctx, const vita::audio::VadFrame& f) {
    vita::msg::FeatureVector v;
    v.names = {"t_s", "energy_db", "floor_db", "band_ratio", "speech", "gate_db"};
    v.values.resize(6);
    v.values << offset_s_ + f.start_s, f.energy_db, f.floor_db, f.band_ratio, f.in_speech ? 1.0 : 0.0,
        std::max(-200.0, vad_->gate_db());
    ctx.publish("frames", v.to_message());
  }

  void publish_turn(vita::Context& ctx, const vita::audio::Turn& t) {
    vita::msg::Event eot;
    eot.label = "end_of_turn";
    eot.data = {{"text", t.text},
                {"speech_s", t.speech_s},
                {"silence_s", t.silence_s},
                {"measured", "audio"},
                {"start_s", t.start_s},
                {"end_s", t.end_s},
                {"waited_s", t.ended_at_s - t.end_s},
                {"segments", t.segments},
                {"mid_sentence", t.mid_sentence},
                {"at_end_of_audio", t.at_end_of_stream},
                {"barge_in", barged_in_turn_}};
    barged_in_turn_ = false;
    ctx.publish("end_of_turn", eot.to_message());
    ctx.log().info("end of turn: {:.2f} s of speech in {} segment(s) after {:.2f} s of silence", t.speech_s, t.segments,
                   t.silence_s);
  }

  vita::audio::VadOptions opt_;
  vita::audio::TurnOptions turn_opt_;
  std::optional<vita::audio::VoiceActivityDetector> vad_;
  int canceller_onset_ms_ = 0;  // configure() sets it
  std::optional<vita::audio::TurnTracker> turns_;
  std::optional<vita::audio::EchoGate> echo_;
  std::vector<float> mono_, reference_mono_;
  std::vector<vita::audio::VadFrame> frames_;
  std::vector<vita::audio::VadEvent> events_;
  double offset_s_ = 0;
  bool end_of_turns_ = true, end_of_input_ = true, publish_frames_ = false, ended_ = false;
  double settled_interval_s_ = 0.1, last_mark_s_ = -1e9;
  std::chrono::milliseconds wait_for_transcript_{0};
  bool holding_ = false, end_after_release_ = false, flushed_ = false, recogniser_ended_ = false;
  int hold_timer_ = -1;
  std::deque<vita::Message> held_;
  // Audio heard after the last reference that has come, with when it arrived here.
  std::deque<std::pair<std::int64_t, vita::Message>> echo_waits_;
  std::int64_t reference_lag_ns_ = 0;  // how long the last reference took to come
  int echo_wait_timer_ = -1;
  std::int64_t heard_ns_ = 0;  // when the audio being processed was heard
  bool barge_in_ = true, echo_gate_on_ = true, barged_in_turn_ = false;
};

}  // namespace

VITA_PLUGIN(Vad)
