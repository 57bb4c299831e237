// actuator.speaker: the robot's voice out. Each utterance (a run of audio chunks ending with
// the `end` mark, or followed by `idle_ms` without audio) is written to one WAV file, so a
// headless run leaves audio one can listen to, and/or played on an ALSA device. The start and
// end of each utterance's playback are published as events, and `spoken` says the line has
// been said, as the session protocol's robot does (docs/session-protocol.md).
#include <vita/vita.hpp>

#include <vita_audio/alsa.hpp>
#include <vita_audio/sound_file.hpp>
#include <vita_audio/stream_marks.hpp>

#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

namespace fs = std::filesystem;

namespace {

class Speaker final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("actuator.speaker", vita::Kind::actuator,
                     "Plays audio on an ALSA device and/or writes one WAV file per utterance");
    c.input("audio", "audio", "The robot's speech; the `end` mark (or idle_ms without audio) ends an utterance");
    c.output("events", "event",
             "playback_start and playback_end, data {utterance, index, file, seconds, rate, channels}");
    c.output("spoken", "event", "label spoken, once per utterance when its playback has ended");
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
    if (directory_.empty() && device_.empty()) {
      throw vita::ConfigError("directory", "set `directory` (WAV files), `device` (ALSA playback), or both");
    }
    if (!directory_.empty()) {
      std::error_code ec;
      fs::create_directories(directory_, ec);
      if (ec || !fs::is_directory(directory_)) {
        throw vita::ConfigError("directory", "cannot create " + directory_ + ": " +
                                                 (ec ? ec.message() : "not a directory"));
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
    if (idle_ns_ > 0) ctx.add_timer(std::chrono::milliseconds(20));
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto chunk = vita::msg::AudioChunk::from_message(in.message);
    const auto mark = vita::audio::read_mark(in.message);
    if (current_ && (chunk.rate != current_->rate || chunk.channels != current_->channels ||
                     (!mark.utterance.empty() && mark.utterance != current_->id))) {
      finish(ctx);  // another utterance began without the last one's end mark
    }
    if (!current_ && (chunk.frames() > 0 || mark.end)) begin(ctx, chunk.rate, chunk.channels, mark.utterance);
    if (current_ && chunk.frames() > 0) {
      if (current_->writer) current_->writer->write(chunk.samples.data(), chunk.frames());
      if (alsa_) alsa_->write(chunk.samples.data(), chunk.frames());
      current_->frames += static_cast<std::int64_t>(chunk.frames());
    }
    last_audio_ns_ = vita::steady_now_ns();
    if (current_ && mark.end) finish(ctx);
  }

  void on_timer(vita::Context& ctx, int) override {
    // Only audio without an utterance id ends by going quiet: a marked line waits for its end
    // mark, however long its next sentence takes to synthesise.
    if (current_ && current_->id.empty() && vita::steady_now_ns() - last_audio_ns_ >= idle_ns_) finish(ctx);
  }

  void stop(vita::Context& ctx) override {
    if (current_) finish(ctx);
  }

 private:
  struct Utterance {
    std::string id;
    int index = 0, rate = 0, channels = 0;
    std::int64_t frames = 0;
    std::string file;
    std::unique_ptr<vita::audio::SoundFileWriter> writer;
  };

  void begin(vita::Context& ctx, int rate, int channels, const std::string& id) {
    current_.emplace();
    current_->id = id;
    current_->index = ++count_;
    current_->rate = rate;
    current_->channels = channels;
    if (!directory_.empty()) {
      char number[16];
      std::snprintf(number, sizeof number, "%04d", current_->index);
      current_->file = (fs::path(directory_) / (prefix_ + "-" + number + ".wav")).string();
      current_->writer = std::make_unique<vita::audio::SoundFileWriter>(current_->file, rate, channels, encoding_);
    }
    if (alsa_) alsa_->configure(rate, channels, latency_ms_);
    publish_event(ctx, "playback_start");
  }

  void finish(vita::Context& ctx) {
    if (current_->writer) current_->writer->close();
    if (alsa_) alsa_->drain();
    publish_event(ctx, "playback_end");
    vita::msg::Event spoken;
    spoken.label = "spoken";
    spoken.data = event_data();
    ctx.publish("spoken", spoken.to_message());
    ctx.log().info("utterance {}: {:.2f} s{}{}", current_->index, seconds(), current_->file.empty() ? "" : " -> ",
                   current_->file);
    current_.reset();
  }

  double seconds() const { return current_->rate > 0 ? static_cast<double>(current_->frames) / current_->rate : 0.0; }

  nlohmann::json event_data() const {
    return {{"utterance", current_->id}, {"index", current_->index}, {"file", current_->file},
            {"seconds", seconds()},      {"rate", current_->rate},   {"channels", current_->channels}};
  }

  void publish_event(vita::Context& ctx, const char* label) {
    vita::msg::Event e;
    e.label = label;
    e.data = event_data();
    ctx.publish("events", e.to_message());
  }

  std::string directory_, device_, prefix_;
  vita::audio::SampleEncoding encoding_ = vita::audio::SampleEncoding::pcm16;
  std::int64_t idle_ns_ = 0, last_audio_ns_ = 0;
  int latency_ms_ = 100, count_ = 0;
  std::unique_ptr<vita::audio::AlsaStream> alsa_;
  std::optional<Utterance> current_;
};

}  // namespace

VITA_PLUGIN(Speaker)
