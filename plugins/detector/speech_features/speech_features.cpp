// detector.speech_features: openSMILE's 25 eGeMAPSv02 low-level descriptors per 10 ms frame
// from the coachee's audio, their per-second summaries (the rupture detector's input) and
// per-turn functionals (for records and policies).
//
// The DSP lives in vita_speech/egemaps.hpp and summary.hpp, tested on synthetic signals with
// known answers; this node resamples to 16 kHz, keeps stream time and matches turns.
//
// Turns come from detector.vad's end_of_turn events, whose start_s / end_s are stream seconds
// of the same audio. The event and the audio reach this node on two ports, which keep no
// order between them, so a turn whose end lies beyond the audio analysed so far waits until
// the frames have caught up (or the stream ends).
#include <vita/vita.hpp>

#include <vita_audio/resampler.hpp>
#include <vita_audio/stream_marks.hpp>
#include <vita_audio/vad.hpp>
#include <vita_speech/egemaps.hpp>
#include <vita_speech/summary.hpp>

#include <deque>
#include <optional>

namespace {

using vita::speech::LldFrame;

struct PendingTurn {
  double start_s = 0, end_s = 0;
  nlohmann::json vad_data;  // what the end_of_turn event said
};

class SpeechFeatures final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("detector.speech_features", vita::Kind::detector,
                     "openSMILE eGeMAPSv02 low-level descriptors per 10 ms, per-second summaries, turn functionals");
    c.version = "0.1.0";
    c.input("audio", "audio", "The coachee's audio (any rate; channels are averaged; resampled to 16 kHz)");
    c.optional_input("turns", "event",
                     "end_of_turn events of detector.vad ({start_s, end_s} in stream seconds): one functional "
                     "summary per turn; its end_of_input is passed on");
    c.output("frames", "features",
             "Per 10 ms frame: frameTime (s) and the 25 LLDs named as openSMILE's LLD CSV (Loudness_sma3, ...)");
    c.output("seconds", "features",
             "Per second of audio: t_s, frames, voiced_fraction, the 25 LLD means, <LLD>_voicedMean for the "
             "voiced-only ones, <LLD>_stddev");
    c.output("turn", "event",
             "speech_features per turn: data {turn, start_s, end_s, frames, voiced_frames, features: {name: "
             "value}} (openSMILE functional names); end_of_input {turns} after the last, once the audio and the "
             "VAD's turns have ended");
    c.param("publish_frames", vita::ParamType::boolean, "Publish every 10 ms frame on `frames`").def(true);
    c.param("publish_seconds", vita::ParamType::boolean, "Publish the per-second summaries on `seconds`").def(true);
    c.param("voicing_threshold", vita::ParamType::number,
            "Window-corrected autocorrelation at the F0 candidate's period that makes a frame voiced")
        .def(0.45)
        .range(0.1, 0.95);
    c.param("min_f0_hz", vita::ParamType::number, "Lowest F0 searched (openSMILE: 55)").def(55.0).range(30, 400);
    c.param("max_f0_hz", vita::ParamType::number, "Highest F0 searched (openSMILE: 1000)").def(1000.0).range(100, 1500);
    c.param("energy_gate", vita::ParamType::number,
            "RMS of the Gaussian-windowed 60 ms frame (full scale 1) at or below which a frame is unvoiced")
        .def(0.001)
        .range(0, 0.5);
    c.param("formant_max_bandwidth_hz", vita::ParamType::number,
            "LPC roots wider than this are not formants (0: every root in 50-5450 Hz, as openSMILE)")
        .def(0.0)
        .range(0, 5000);
    c.param("history_s", vita::ParamType::number, "Frames kept for turn summaries: the longest turn summarised")
        .def(300.0)
        .range(5, 7200);
    return c;
  }

  void configure(const vita::Params& p) override {
    publish_frames_ = p.get<bool>("publish_frames");
    publish_seconds_ = p.get<bool>("publish_seconds");
    options_.voicing_threshold = p.get<double>("voicing_threshold");
    options_.min_f0_hz = p.get<double>("min_f0_hz");
    options_.max_f0_hz = p.get<double>("max_f0_hz");
    options_.energy_gate = p.get<double>("energy_gate");
    options_.formant_max_bandwidth_hz = p.get<double>("formant_max_bandwidth_hz");
    if (options_.min_f0_hz >= options_.max_f0_hz) {
      throw vita::ConfigError("min_f0_hz", "min_f0_hz (" + std::to_string(options_.min_f0_hz) +
                                               ") must be below max_f0_hz (" + std::to_string(options_.max_f0_hz) +
                                               ")");
    }
    history_frames_ = static_cast<std::size_t>(p.get<double>("history_s") * vita::speech::kRate / vita::speech::kHop);
    extractor_.emplace(options_);
    frame_names_ = {"frameTime"};
    for (const auto& n : vita::speech::lld_names()) frame_names_.push_back(n);
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "turns") {
      const auto e = vita::msg::Event::from_message(in.message);
      if (e.label == "end_of_input") {
        // No turn follows: once the audio has ended and every turn is summarised, say so.
        turns_ended_ = true;
        pass_end(ctx);
        return;
      }
      if (e.label != "end_of_turn") return;
      PendingTurn t;
      t.start_s = e.data.value("start_s", 0.0);
      t.end_s = e.data.value("end_s", 0.0);
      t.vad_data = e.data;
      pending_.push_back(std::move(t));
      // After the end of the stream no more frames come: a turn ending in the last 50 ms of
      // audio (no complete 60 ms frame there) is summarised with what there is.
      summarise_ready(ctx, ended_);
      return;
    }
    if (ended_) return;  // audio after the end mark (a looping source restarted) is ignored
    const auto chunk = vita::msg::AudioChunk::from_message(in.message);
    const auto mark = vita::audio::read_mark(in.message);
    if (chunk.frames() > 0) {
      if (!resampler_ || resampler_->in_rate() != chunk.rate) {
        if (resampler_) flush_resampler(ctx);
        try {
          resampler_.emplace(chunk.rate, vita::speech::kRate, 1);
        } catch (const std::exception& e) {
          throw std::runtime_error(std::string("audio from ") + in.message.header.source + " at " +
                                   std::to_string(chunk.rate) + " Hz: " + e.what());
        }
      }
      vita::audio::downmix(chunk.samples.data(), chunk.frames(), chunk.channels, mono_);
      resampled_.clear();
      resampler_->process(mono_.data(), mono_.size(), resampled_);
      analyse(ctx, resampled_);
    }
    if (mark.end && mark.utterance.empty()) end_stream(ctx);
  }

  void stop(vita::Context& ctx) override {
    if (!ended_) end_stream(ctx);
  }

 private:
  void flush_resampler(vita::Context& ctx) {
    resampled_.clear();
    resampler_->flush(resampled_);
    analyse(ctx, resampled_);
  }

  void analyse(vita::Context& ctx, const std::vector<float>& samples) {
    if (samples.empty()) return;
    frames_.clear();
    extractor_->process(samples.data(), samples.size(), frames_);
    handle_frames(ctx);
    summarise_ready(ctx, false);
  }

  void end_stream(vita::Context& ctx) {
    ended_ = true;
    if (resampler_) flush_resampler(ctx);
    frames_.clear();
    extractor_->finish(frames_);
    handle_frames(ctx);
    seconds_out_.clear();
    seconds_.finish(seconds_out_);
    publish_seconds(ctx);
    summarise_ready(ctx, true);
    pass_end(ctx);
  }

  // After the VAD's end_of_input and the audio's end, with every turn summarised: end_of_input
  // on `turn`, behind the last functionals, so that a consumer waiting for a turn's features
  // (utility.session) knows that no more are coming.
  void pass_end(vita::Context& ctx) {
    if (!turns_ended_ || !ended_ || end_passed_) return;
    summarise_ready(ctx, true);
    end_passed_ = true;
    vita::msg::Event e;
    e.label = "end_of_input";
    e.data = {{"turns", turns_}};
    ctx.publish("turn", e.to_message());
  }

  void handle_frames(vita::Context& ctx) {
    seconds_out_.clear();
    for (const auto& f : frames_) {
      if (publish_frames_) {
        vita::msg::FeatureVector v;
        v.names = frame_names_;
        v.values.resize(static_cast<Eigen::Index>(frame_names_.size()));
        v.values[0] = f.t_s;
        for (std::size_t i = 0; i < f.values.size(); ++i) v.values[static_cast<Eigen::Index>(i + 1)] = f.values[i];
        ctx.publish("frames", v.to_message());
      }
      seconds_.add(f, seconds_out_);
      history_.push_back(f);
      if (history_.size() > history_frames_) history_.pop_front();
    }
    publish_seconds(ctx);
  }

  void publish_seconds(vita::Context& ctx) {
    if (!publish_seconds_) return;
    for (const auto& s : seconds_out_) {
      const auto values = vita::speech::second_feature_values(s);
      vita::msg::FeatureVector v;
      v.names = vita::speech::second_feature_names();
      v.values = Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
      ctx.publish("seconds", v.to_message());
    }
  }

  // Summarises every waiting turn whose end the analysed frames have reached (all of them at
  // the end of the stream).
  void summarise_ready(vita::Context& ctx, bool at_end) {
    const double analysed_to = history_.empty() ? 0.0 : history_.back().t_s + 0.010;
    while (!pending_.empty() && (at_end || pending_.front().end_s <= analysed_to)) {
      const auto turn = std::move(pending_.front());
      pending_.pop_front();
      std::vector<LldFrame> span;
      for (const auto& f : history_)
        if (f.t_s + 0.020 >= turn.start_s && f.t_s <= turn.end_s) span.push_back(f);
      const auto summary = vita::speech::summarise_turn(span, turn.start_s, turn.end_s);
      nlohmann::json features = nlohmann::json::object();
      for (const auto& [name, value] : summary.features) features[name] = value;
      ++turns_;
      vita::msg::Event e;
      e.label = "speech_features";
      e.data = {{"turn", turns_},
                {"start_s", turn.start_s},
                {"end_s", turn.end_s},
                {"frames", summary.frames},
                {"voiced_frames", summary.voiced},
                {"speech_s", turn.vad_data.value("speech_s", 0.0)},
                {"features", std::move(features)}};
      if (!history_.empty() && turn.start_s + 1e-9 < history_.front().t_s) {
        e.data["truncated"] = true;  // longer than history_s: only its end is summarised
      }
      ctx.publish("turn", e.to_message());
    }
  }

  vita::speech::ExtractorOptions options_;
  std::optional<vita::speech::LldExtractor> extractor_;
  std::optional<vita::audio::Resampler> resampler_;
  vita::speech::SecondSummarizer seconds_;
  std::vector<std::string> frame_names_;
  std::vector<float> mono_, resampled_;
  std::vector<LldFrame> frames_;
  std::vector<vita::speech::SecondSummary> seconds_out_;
  std::deque<LldFrame> history_;
  std::size_t history_frames_ = 30000;
  std::deque<PendingTurn> pending_;
  long long turns_ = 0;
  bool publish_frames_ = true, publish_seconds_ = true, ended_ = false, turns_ended_ = false, end_passed_ = false;
};

}  // namespace

VITA_PLUGIN(SpeechFeatures)
