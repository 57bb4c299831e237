// sensor.microphone: live audio from an ALSA capture device, in chunks of a set duration. The
// device is opened and configured at configure time, so a missing or unsuitable device stops
// the start with its name and ALSA's reason, before anything else runs.
//
// Capture is non-blocking: a timer collects what has arrived, so the node's thread never waits
// on the device and the scheduler's stop is seen at once.
#include <vita/vita.hpp>

#include <vita_audio/alsa.hpp>

#include <spdlog/spdlog.h>

#include <cmath>
#include <memory>

namespace {

class Microphone final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("sensor.microphone", vita::Kind::sensor, "Captures audio from an ALSA device");
    c.output("audio", "audio", "f32 chunks of chunk_ms at `rate`, `channels` interleaved");
    c.param("device", vita::ParamType::string, "ALSA capture device, e.g. \"default\", \"hw:1,0\", \"plughw:1\"")
        .def("default");
    c.param("rate", vita::ParamType::integer, "Samples per second").def(16000).range(8000, 192000);
    c.param("channels", vita::ParamType::integer, "Channels").def(1).range(1, 8);
    c.param("chunk_ms", vita::ParamType::integer, "Duration of each chunk").def(20).range(5, 1000);
    c.param("latency_ms", vita::ParamType::integer, "ALSA buffer length").def(100).range(10, 2000);
    return c;
  }

  void configure(const vita::Params& p) override {
    const auto device = p.get<std::string>("device");
    if (device.empty()) throw vita::ConfigError("device", "no capture device given");
    rate_ = static_cast<int>(p.get<long long>("rate"));
    channels_ = static_cast<int>(p.get<long long>("channels"));
    chunk_ms_ = static_cast<int>(p.get<long long>("chunk_ms"));
    chunk_frames_ = static_cast<std::size_t>(std::lround(rate_ * chunk_ms_ / 1000.0));
    try {
      alsa_ = std::make_unique<vita::audio::AlsaStream>(device, vita::audio::AlsaStream::Direction::capture);
      alsa_->configure(rate_, channels_, static_cast<int>(p.get<long long>("latency_ms")));
    } catch (const std::exception& e) {
      throw vita::ConfigError("device", e.what());
    }
  }

  void start(vita::Context& ctx) override {
    alsa_->start();
    ctx.log().info("capturing from {} at {} Hz, {} ch, {} ms chunks", alsa_->device(), rate_, channels_, chunk_ms_);
    // Four looks per chunk: a chunk leaves at most a quarter of its duration after it is complete.
    ctx.add_timer(std::chrono::microseconds(chunk_ms_ * 250));
  }

  void on_timer(vita::Context& ctx, int) override {
    const std::size_t ch = static_cast<std::size_t>(channels_);
    for (;;) {
      const std::size_t have = pending_.size() / ch;
      pending_.resize((have + chunk_frames_) * ch);
      const std::size_t got = alsa_->read_available(pending_.data() + have * ch, chunk_frames_);
      pending_.resize((have + got) * ch);
      while (pending_.size() >= chunk_frames_ * ch) {
        vita::msg::AudioChunk chunk;
        chunk.rate = rate_;
        chunk.channels = channels_;
        chunk.samples.assign(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(chunk_frames_ * ch));
        pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(chunk_frames_ * ch));
        ctx.publish("audio", chunk.to_message());
      }
      if (got == 0) return;
    }
  }

 private:
  std::unique_ptr<vita::audio::AlsaStream> alsa_;
  int rate_ = 16000, channels_ = 1, chunk_ms_ = 20;
  std::size_t chunk_frames_ = 320;
  std::vector<float> pending_;
};

}  // namespace

VITA_PLUGIN(Microphone)
