// sensor.audio_file: a sound file played into the pipeline as audio chunks, in real time (as a
// microphone would deliver it) or as fast as the consumers take it. This is how tests, demos
// and replays feed speech. The last chunk carries the `end` mark (docs/messages.md), so the
// nodes downstream know the stream is over before the pipeline stops.
#include <vita/vita.hpp>

#include <vita_audio/resampler.hpp>
#include <vita_audio/sound_file.hpp>
#include <vita_audio/stream_marks.hpp>
#include <vita_audio/vad.hpp>

#include <spdlog/spdlog.h>

#include <cmath>
#include <memory>
#include <optional>

namespace {

// As fast as possible still returns to the scheduler every so many chunks, so a stop request
// is seen promptly even when the file loops forever.
constexpr int kFastChunksPerTick = 64;

class AudioFile final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("sensor.audio_file", vita::Kind::sensor,
                     "Plays a WAV/FLAC file (libsndfile) into the pipeline as audio chunks");
    c.output("audio", "audio", "f32 chunks of chunk_ms; the last carries end: true (unless looping)");
    c.param("file", vita::ParamType::path, "The sound file (WAV, FLAC, or anything libsndfile reads)");
    c.param("chunk_ms", vita::ParamType::integer, "Duration of each chunk").def(20).range(1, 1000);
    c.param("realtime", vita::ParamType::boolean,
            "Pace the chunks at the file's own speed (false: as fast as the consumers take them)")
        .def(true);
    c.param("loop", vita::ParamType::boolean, "Start again at the end, for ever (no end mark)").def(false);
    c.param("rate", vita::ParamType::integer, "Resample to this rate (0: keep the file's rate)")
        .def(0)
        .range(0, 384000);
    c.param("mono", vita::ParamType::boolean, "Average the channels into one").def(false);
    c.param("stop_at_end", vita::ParamType::boolean,
            "Ask the pipeline to stop once the file has been played (after the consumers drain)")
        .def(true);
    return c;
  }

  void configure(const vita::Params& p) override {
    path_ = p.get<std::string>("file");
    if (path_.empty()) throw vita::ConfigError("file", "no file given");
    try {
      reader_ = std::make_unique<vita::audio::SoundFileReader>(path_);
    } catch (const std::exception& e) {
      throw vita::ConfigError("file", e.what());
    }
    if (reader_->frames() == 0) throw vita::ConfigError("file", path_ + ": has no audio frames");
    chunk_ms_ = static_cast<int>(p.get<long long>("chunk_ms"));
    realtime_ = p.get<bool>("realtime");
    loop_ = p.get<bool>("loop");
    mono_ = p.get<bool>("mono");
    stop_at_end_ = p.get<bool>("stop_at_end");
    out_channels_ = mono_ ? 1 : reader_->channels();
    const int wanted = static_cast<int>(p.get<long long>("rate"));
    out_rate_ = wanted == 0 ? reader_->rate() : wanted;
    try {
      resampler_.emplace(reader_->rate(), out_rate_, out_channels_);
    } catch (const std::exception& e) {
      throw vita::ConfigError("rate", e.what());
    }
    in_chunk_frames_ =
        std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(reader_->rate() * chunk_ms_ / 1000.0)));
  }

  void start(vita::Context& ctx) override {
    ctx.log().info("playing {} ({}, {} Hz, {} ch, {:.2f} s) at {} Hz, {} ch, {}", path_, reader_->format_name(),
                   reader_->rate(), reader_->channels(), static_cast<double>(reader_->frames()) / reader_->rate(),
                   out_rate_, out_channels_, realtime_ ? "in real time" : "as fast as possible");
    started_ns_ = vita::steady_now_ns();
    pending_ = next_chunk();
    ctx.add_timer(realtime_ ? std::chrono::milliseconds(chunk_ms_) : std::chrono::milliseconds(1));
  }

  void on_timer(vita::Context& ctx, int) override {
    if (done_) return;
    long long budget = kFastChunksPerTick;
    if (realtime_) {
      // Chunks due by now, from the start: a chunk is due once its duration has passed, as a
      // microphone's buffer is, and ticks the scheduler skipped are made up here.
      const auto elapsed = vita::steady_now_ns() - started_ns_;
      budget = elapsed / (static_cast<long long>(chunk_ms_) * 1'000'000) - published_;
    }
    for (; budget > 0 && !done_; --budget) publish_one(ctx);
  }

 private:
  // Reads and converts the next chunk; nullopt at the end of a file that does not loop.
  std::optional<std::vector<float>> next_chunk() {
    std::vector<float> raw(in_chunk_frames_ * static_cast<std::size_t>(reader_->channels()));
    std::size_t got = reader_->read(raw.data(), in_chunk_frames_);
    if (got == 0 && loop_) {
      reader_->rewind();
      got = reader_->read(raw.data(), in_chunk_frames_);
    }
    if (got == 0) return std::nullopt;
    raw.resize(got * static_cast<std::size_t>(reader_->channels()));
    if (mono_ && reader_->channels() > 1) {
      std::vector<float> mono;
      vita::audio::downmix(raw.data(), got, reader_->channels(), mono);
      raw = std::move(mono);
    }
    std::vector<float> out;
    resampler_->process(raw.data(), got, out);
    return out;
  }

  void publish_one(vita::Context& ctx) {
    vita::msg::AudioChunk chunk;
    chunk.rate = out_rate_;
    chunk.channels = out_channels_;
    chunk.samples = std::move(*pending_);
    pending_ = next_chunk();
    vita::audio::StreamMark mark;
    if (!pending_) {
      resampler_->flush(chunk.samples);  // the resampler's last frames belong to the last chunk
      mark.end = true;
      done_ = true;
    }
    auto message = chunk.to_message();
    vita::audio::write_mark(message, mark);
    ctx.publish("audio", std::move(message));
    ++published_;
    if (done_) {
      ctx.log().info("end of {} after {} chunks", path_, published_);
      if (stop_at_end_) ctx.request_stop("end of " + path_);
    }
  }

  std::string path_;
  std::unique_ptr<vita::audio::SoundFileReader> reader_;
  std::optional<vita::audio::Resampler> resampler_;
  std::optional<std::vector<float>> pending_;
  int chunk_ms_ = 20, out_rate_ = 16000, out_channels_ = 1;
  std::size_t in_chunk_frames_ = 320;
  bool realtime_ = true, loop_ = false, mono_ = false, stop_at_end_ = true, done_ = false;
  std::int64_t started_ns_ = 0;
  long long published_ = 0;
};

}  // namespace

VITA_PLUGIN(AudioFile)
