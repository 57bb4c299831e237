// actuator.speaker: the robot's voice out. Each utterance (a run of audio chunks ending with
// the `end` mark, or followed by `idle_ms` without audio) is written to one WAV file, so a
// headless run leaves audio one can listen to, and/or played on an ALSA device. The start and
// end of each utterance's playback are published as events, and `spoken` says the line has
// been said, as the session protocol's robot does (docs/session-protocol.md).
//
// Playback never blocks the node's thread: audio waits in a queue and a timer hands ALSA only
// what fits in its buffer (or, for paced WAV files, what the clock says has been played), so
// a `barge_in` or `stop` on `control` is handled at once and ends the line mid-word.
#include <vita/vita.hpp>

#include <vita_audio/alsa.hpp>
#include <vita_audio/sound_file.hpp>
#include <vita_audio/stream_marks.hpp>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <memory>

namespace fs = std::filesystem;

namespace {

class Speaker final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c(
        "actuator.speaker", vita::Kind::actuator,
        "Plays audio on an ALSA device and/or writes one WAV file per utterance; stops or ducks on barge-in");
    c.input("audio", "audio", "The robot's speech; the `end` mark (or idle_ms without audio) ends an utterance");
    c.optional_input("control", "event",
                     "barge_in (the coachee started speaking: stop or duck, per on_barge_in) or stop (stop at once)");
    c.output("events", "event",
             "playback_start and playback_end, data {utterance, index, file, seconds, rate, channels, interrupted, "
             "ducked}");
    c.output("spoken", "event", "label spoken, once per utterance when its playback has ended (or was stopped)");
    c.output("played", "audio", "The samples as they are played (after ducking): the echo reference for detector.vad");
    c.param("directory", vita::ParamType::path, "Write utterance-NNNN.wav files here (\"\": no files)").def("");
    c.param("device", vita::ParamType::string, "ALSA playback device, e.g. \"default\" or \"hw:0,0\" (\"\": none)")
        .def("");
    c.param("prefix", vita::ParamType::string, "File name prefix").def("utterance");
    c.param("encoding", vita::ParamType::string, "WAV sample encoding").def("pcm16").one_of({"pcm16", "float32"});
    c.param("idle_ms", vita::ParamType::integer,
            "Audio without an utterance id ends its utterance after this long without audio (0: only at marks)")
        .def(500)
        .range(0, 60000);
    c.param("latency_ms", vita::ParamType::integer, "ALSA buffer length").def(100).range(10, 2000);
    c.param("realtime", vita::ParamType::boolean,
            "Without a device: play the WAV files at the audio's pace, so a line lasts its duration and can be "
            "stopped mid-line (false: each file is written as fast as its audio arrives)")
        .def(false);
    c.param("speedup", vita::ParamType::number, "With realtime files: how much faster than the wall clock they play")
        .def(1.0)
        .range(0.1, 100);
    c.param("on_barge_in", vita::ParamType::string, "What a barge_in on `control` does to the line being played")
        .def("stop")
        .one_of({"stop", "duck", "ignore"});
    c.param("duck_db", vita::ParamType::number, "Gain for the rest of a ducked line").def(-20.0).range(-60, 0);
    c.param("tick_ms", vita::ParamType::integer, "How often queued audio is handed on while a line plays")
        .def(5)
        .range(1, 50);
    return c;
  }

  void configure(const vita::Params& p) override {
    directory_ = p.get<std::string>("directory");
    device_ = p.get<std::string>("device");
    prefix_ = p.get<std::string>("prefix");
    encoding_ = p.get<std::string>("encoding") == "float32" ? vita::audio::SampleEncoding::float32
                                                            : vita::audio::SampleEncoding::pcm16;
    idle_ns_ = p.get<long long>("idle_ms") * 1'000'000;
    latency_ms_ = static_cast<int>(p.get<long long>("latency_ms"));
    realtime_ = p.get<bool>("realtime");
    speedup_ = p.get<double>("speedup");
    on_barge_in_ = p.get<std::string>("on_barge_in");
    duck_gain_ = static_cast<float>(std::pow(10.0, p.get<double>("duck_db") / 20.0));
    tick_ns_ = p.get<long long>("tick_ms") * 1'000'000;
    if (directory_.empty() && device_.empty()) {
      throw vita::ConfigError("directory", "set `directory` (WAV files), `device` (ALSA playback), or both");
    }
    if (!directory_.empty()) {
      std::error_code ec;
      fs::create_directories(directory_, ec);
      if (ec || !fs::is_directory(directory_)) {
        throw vita::ConfigError("directory",
                                "cannot create " + directory_ + ": " + (ec ? ec.message() : "not a directory"));
      }
    }
    if (!device_.empty()) {
      try {
        alsa_ = std::make_unique<vita::audio::AlsaStream>(device_, vita::audio::AlsaStream::Direction::playback);
      } catch (const std::exception& e) {
        throw vita::ConfigError("device", e.what());
      }
    }
  }

  void start(vita::Context& ctx) override {
    if (paced() || idle_ns_ > 0) ctx.add_timer(std::chrono::nanoseconds(paced() ? tick_ns_ : 20'000'000));
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "control") {
      control(ctx, in.message);
      return;
    }
    const auto chunk = vita::msg::AudioChunk::from_message(in.message);
    const auto mark = vita::audio::read_mark(in.message);
    // The rest of a line that was stopped is not played; its end mark closes the matter.
    if (auto it = std::find(stopped_ids_.begin(), stopped_ids_.end(), mark.utterance);
        !mark.utterance.empty() && it != stopped_ids_.end()) {
      if (mark.end) stopped_ids_.erase(it);
      return;
    }
    // (An empty chunk that only carries the end mark may name any rate.)
    const bool format_changed = !lines_.empty() && chunk.frames() > 0 &&
                                (chunk.rate != lines_.back().rate || chunk.channels != lines_.back().channels);
    if (!lines_.empty() && !lines_.back().ended &&
        (format_changed || (!mark.utterance.empty() && mark.utterance != lines_.back().id))) {
      lines_.back().ended = true;  // another utterance began without the last one's end mark
    }
    if ((lines_.empty() || lines_.back().ended) && (chunk.frames() > 0 || mark.end)) {
      Line line;
      line.id = mark.utterance;
      line.rate = chunk.rate;
      line.channels = chunk.channels;
      lines_.push_back(std::move(line));
    }
    if (!lines_.empty() && !lines_.back().ended) {
      auto& line = lines_.back();
      line.samples.insert(line.samples.end(), chunk.samples.begin(), chunk.samples.end());
      if (mark.end) line.ended = true;
      if (mark.end) line.said = vita::audio::read_line(in.message);
    }
    last_audio_ns_ = vita::steady_now_ns();
    pump(ctx);
  }

  void on_timer(vita::Context& ctx, int) override {
    // Only audio without an utterance id ends by going quiet: a marked line waits for its end
    // mark, however long its next sentence takes to synthesise.
    if (idle_ns_ > 0 && !lines_.empty() && !lines_.back().ended && lines_.back().id.empty() &&
        vita::steady_now_ns() - last_audio_ns_ >= idle_ns_) {
      lines_.back().ended = true;
    }
    pump(ctx);
  }

  // The pipeline stops: what has arrived is still written out (and heard, with a device).
  void stop(vita::Context& ctx) override {
    while (!lines_.empty()) {
      auto& line = lines_.front();
      line.ended = true;
      if (!line.started) begin(ctx, line);
      const std::size_t rest = line.frames() - line.played;
      if (line.writer) line.writer->write(line.samples.data() + line.played * line.stride(), rest);
      if (alsa_) alsa_->write(line.samples.data() + line.played * line.stride(), rest);
      line.played = line.frames();
      if (alsa_) alsa_->drain();
      finish(ctx, line);
      lines_.pop_front();
    }
  }

 private:
  struct Line {
    std::string id;
    int index = 0, rate = 0, channels = 0;
    std::vector<float> samples;  // interleaved, as received
    std::size_t played = 0;      // frames handed to the file / device
    bool ended = false, started = false, interrupted = false, ducked = false;
    float gain = 1.0f;
    double credit = 0;  // realtime files: frames the clock allows but not yet written
    std::int64_t clock_ns = 0;
    std::string file;
    std::unique_ptr<vita::audio::SoundFileWriter> writer;
    nlohmann::json barge_in;  // the control event that stopped or ducked it
    nlohmann::json said;      // {text, kind} of the line, from the TTS's end mark; null when none came

    std::size_t stride() const { return static_cast<std::size_t>(channels); }
    std::size_t frames() const { return channels > 0 ? samples.size() / stride() : 0; }
  };

  bool paced() const { return alsa_ != nullptr || realtime_; }

  // Hands on what is due of the line at the front of the queue, and starts the next line
  // when one has been heard to its end.
  void pump(vita::Context& ctx) {
    while (!lines_.empty()) {
      auto& line = lines_.front();
      if (!line.started) {
        if (line.frames() == 0 && !line.ended) return;
        begin(ctx, line);
      }
      const std::size_t available = line.frames() - line.played;
      std::size_t n = available;
      const std::int64_t now = vita::steady_now_ns();
      if (alsa_ || realtime_) {
        // Realtime files: the clock decides. Credit never runs ahead of an underrun (a late
        // sentence), or the file would catch up in one burst afterwards.
        line.credit += static_cast<double>(now - line.clock_ns) * 1e-9 * line.rate * speedup_;
        line.clock_ns = now;
        n = std::min(available, static_cast<std::size_t>(line.credit));
      }
      if (n > 0 || alsa_) n = play(ctx, line, n);
      if (realtime_ && !alsa_) {
        line.credit -= static_cast<double>(n);
        if (n == available && !line.ended) line.credit = std::min(line.credit, tick_frames(line));
      }
      if (!line.ended || line.played < line.frames()) return;
      if (alsa_ && alsa_->pending_frames() > 0) return;  // still being heard
      finish(ctx, line);
      lines_.pop_front();
    }
  }

  // Writes up to `n` frames (with a device: what its buffer takes); returns the frames played.
  std::size_t play(vita::Context& ctx, Line& line, std::size_t n) {
    const float* from = line.samples.data() + line.played * line.stride();
    std::vector<float> scaled;
    if (line.gain != 1.0f) {
      const std::size_t count = (alsa_ ? line.frames() - line.played : n) * line.stride();
      scaled.assign(from, from + count);
      for (auto& x : scaled) x *= line.gain;
      from = scaled.data();
    }
    if (alsa_) n = alsa_->write_some(from, line.frames() - line.played);
    if (n == 0) return 0;
    if (line.writer) line.writer->write(from, n);
    line.played += n;
    vita::msg::AudioChunk out;
    out.rate = line.rate;
    out.channels = line.channels;
    out.samples.assign(from, from + n * line.stride());
    auto m = out.to_message();
    vita::audio::write_mark(m, {false, line.id});
    ctx.publish("played", std::move(m));
    return n;
  }

  double tick_frames(const Line& line) const { return static_cast<double>(tick_ns_) * 1e-9 * line.rate * speedup_; }

  void begin(vita::Context& ctx, Line& line) {
    line.started = true;
    line.index = ++count_;
    line.clock_ns = vita::steady_now_ns();
    line.credit = tick_frames(line);  // the first samples leave at once
    if (!directory_.empty()) {
      char number[16];
      std::snprintf(number, sizeof number, "%04d", line.index);
      line.file = (fs::path(directory_) / (prefix_ + "-" + number + ".wav")).string();
      line.writer = std::make_unique<vita::audio::SoundFileWriter>(line.file, line.rate, line.channels, encoding_);
    }
    if (alsa_) alsa_->configure(line.rate, line.channels, latency_ms_);
    publish_event(ctx, line, "playback_start");
  }

  void finish(vita::Context& ctx, Line& line) {
    if (line.writer) line.writer->close();
    publish_event(ctx, line, "playback_end");
    vita::msg::Event spoken;
    spoken.label = "spoken";
    spoken.data = event_data(line);
    ctx.publish("spoken", spoken.to_message());
    ctx.log().info("utterance {}: {:.2f} s{}{}{}", line.index, seconds(line), line.interrupted ? " (interrupted)" : "",
                   line.file.empty() ? "" : " -> ", line.file);
  }

  void control(vita::Context& ctx, const vita::Message& m) {
    const auto e = vita::msg::Event::from_message(m);
    const bool barge_in = e.label == "barge_in";
    if (!barge_in && e.label != "stop") return;
    if (lines_.empty() || !lines_.front().started) return;  // nothing is being said
    nlohmann::json why = {{"label", e.label}, {"data", e.data}, {"source", m.header.source}};
    // From the control event's publication to the line's stop: the speaker's share of the
    // barge-in latency.
    why["handled_after_ms"] = static_cast<double>(vita::steady_now_ns() - m.header.steady_ns) / 1e6;
    if (barge_in && on_barge_in_ == "ignore") return;
    if (barge_in && on_barge_in_ == "duck") {
      auto& line = lines_.front();
      if (line.ducked) return;
      line.ducked = true;
      line.gain = duck_gain_;
      line.barge_in = why;
      ctx.log().info("utterance {} ducked: {}", line.index, e.label);
      return;
    }
    // Stop: the line being said ends here, and so do the lines queued after it.
    std::size_t heard = lines_.front().played;
    if (alsa_) {
      heard -= std::min(heard, alsa_->pending_frames());
      alsa_->drop();
    }
    bool first = true;
    while (!lines_.empty()) {
      auto& line = lines_.front();
      if (!line.started) begin(ctx, line);
      line.interrupted = true;
      line.barge_in = why;
      if (first) line.played = heard;  // the frames in ALSA's buffer were never heard
      first = false;
      if (!line.ended && !line.id.empty()) {
        stopped_ids_.push_back(line.id);
        if (stopped_ids_.size() > 64) stopped_ids_.pop_front();
      }
      finish(ctx, line);
      lines_.pop_front();
    }
  }

  double seconds(const Line& line) const { return line.rate > 0 ? static_cast<double>(line.played) / line.rate : 0.0; }

  nlohmann::json event_data(const Line& line) const {
    nlohmann::json d = {{"utterance", line.id},
                        {"index", line.index},
                        {"file", line.file},
                        {"seconds", seconds(line)},
                        {"rate", line.rate},
                        {"channels", line.channels},
                        {"interrupted", line.interrupted},
                        {"ducked", line.ducked}};
    // The line's text and kind, from the TTS's end mark: the session protocol's `spoken`
    // data, which a listener such as a simulated coachee answers by.
    for (const char* key : {"text", "kind"})
      if (line.said.is_object() && line.said.contains(key)) d[key] = line.said[key];
    if (line.interrupted || line.ducked) {
      d["received_s"] = line.rate > 0 ? static_cast<double>(line.frames()) / line.rate : 0.0;
      d["barge_in"] = line.barge_in;
    }
    return d;
  }

  void publish_event(vita::Context& ctx, const Line& line, const char* label) {
    vita::msg::Event e;
    e.label = label;
    e.data = event_data(line);
    ctx.publish("events", e.to_message());
  }

  std::string directory_, device_, prefix_, on_barge_in_;
  vita::audio::SampleEncoding encoding_ = vita::audio::SampleEncoding::pcm16;
  std::int64_t idle_ns_ = 0, last_audio_ns_ = 0, tick_ns_ = 5'000'000;
  int latency_ms_ = 100, count_ = 0;
  bool realtime_ = false;
  double speedup_ = 1.0;
  float duck_gain_ = 0.1f;
  std::unique_ptr<vita::audio::AlsaStream> alsa_;
  std::deque<Line> lines_;
  std::deque<std::string> stopped_ids_;
};

}  // namespace

VITA_PLUGIN(Speaker)
