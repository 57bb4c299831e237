#include <vita_audio/alsa.hpp>

#include <alsa/asoundlib.h>

#include <algorithm>
#include <stdexcept>

namespace vita::audio {

namespace {
snd_pcm_t* pcm(void* p) { return static_cast<snd_pcm_t*>(p); }
}  // namespace

AlsaStream::AlsaStream(const std::string& device, Direction direction) : device_(device) {
  snd_pcm_t* handle = nullptr;
  const bool capture = direction == Direction::capture;
  const int rc = snd_pcm_open(&handle, device.c_str(), capture ? SND_PCM_STREAM_CAPTURE : SND_PCM_STREAM_PLAYBACK,
                              capture ? SND_PCM_NONBLOCK : 0);
  if (rc < 0) {
    throw std::runtime_error(std::string("cannot open ALSA ") + (capture ? "capture" : "playback") + " device '" +
                             device + "': " + snd_strerror(rc));
  }
  pcm_ = handle;
}

AlsaStream::~AlsaStream() {
  if (pcm_) snd_pcm_close(pcm(pcm_));
}

void AlsaStream::configure(int rate, int channels, int latency_ms) {
  if (rate == rate_ && channels == channels_) return;
  const int rc = snd_pcm_set_params(pcm(pcm_), SND_PCM_FORMAT_FLOAT_LE, SND_PCM_ACCESS_RW_INTERLEAVED,
                                    static_cast<unsigned>(channels), static_cast<unsigned>(rate), 1,
                                    static_cast<unsigned>(latency_ms) * 1000u);
  if (rc < 0) {
    throw std::runtime_error("ALSA device '" + device_ + "' refuses " + std::to_string(channels) + " ch at " +
                             std::to_string(rate) + " Hz: " + snd_strerror(rc));
  }
  rate_ = rate;
  channels_ = channels;
}

void AlsaStream::write(const float* interleaved, std::size_t frames) {
  while (frames > 0) {
    snd_pcm_sframes_t n = snd_pcm_writei(pcm(pcm_), interleaved, frames);
    if (n < 0) {
      n = snd_pcm_recover(pcm(pcm_), static_cast<int>(n), 1);
      if (n < 0)
        throw std::runtime_error("ALSA write on '" + device_ + "' failed: " + snd_strerror(static_cast<int>(n)));
      continue;
    }
    frames -= static_cast<std::size_t>(n);
    interleaved += static_cast<std::size_t>(n) * static_cast<std::size_t>(channels_);
  }
}

void AlsaStream::drain() {
  snd_pcm_drain(pcm(pcm_));
  snd_pcm_prepare(pcm(pcm_));
}

std::size_t AlsaStream::write_some(const float* interleaved, std::size_t frames) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    snd_pcm_sframes_t room = snd_pcm_avail_update(pcm(pcm_));
    if (room < 0) {
      // An underrun (the line's next sentence came late): recover and write again.
      if (snd_pcm_recover(pcm(pcm_), static_cast<int>(room), 1) < 0) {
        throw std::runtime_error("ALSA playback on '" + device_ + "' failed: " + snd_strerror(static_cast<int>(room)));
      }
      continue;
    }
    const auto n = std::min(frames, static_cast<std::size_t>(room));
    if (n == 0) return 0;
    const snd_pcm_sframes_t written = snd_pcm_writei(pcm(pcm_), interleaved, n);
    if (written >= 0) {
      // A line shorter than ALSA's start threshold would otherwise wait silently for more.
      if (snd_pcm_state(pcm(pcm_)) == SND_PCM_STATE_PREPARED) snd_pcm_start(pcm(pcm_));
      return static_cast<std::size_t>(written);
    }
    if (snd_pcm_recover(pcm(pcm_), static_cast<int>(written), 1) < 0) {
      throw std::runtime_error("ALSA write on '" + device_ + "' failed: " + snd_strerror(static_cast<int>(written)));
    }
  }
  return 0;
}

std::size_t AlsaStream::pending_frames() {
  snd_pcm_sframes_t delay = 0;
  if (snd_pcm_state(pcm(pcm_)) != SND_PCM_STATE_RUNNING) return 0;
  if (snd_pcm_delay(pcm(pcm_), &delay) < 0 || delay < 0) return 0;
  return static_cast<std::size_t>(delay);
}

void AlsaStream::drop() {
  snd_pcm_drop(pcm(pcm_));
  snd_pcm_prepare(pcm(pcm_));
}

void AlsaStream::start() {
  const int rc = snd_pcm_start(pcm(pcm_));
  if (rc < 0) throw std::runtime_error("cannot start capture on '" + device_ + "': " + snd_strerror(rc));
}

std::size_t AlsaStream::read_available(float* interleaved, std::size_t max_frames) {
  for (;;) {
    const snd_pcm_sframes_t n = snd_pcm_readi(pcm(pcm_), interleaved, max_frames);
    if (n >= 0) return static_cast<std::size_t>(n);
    if (n == -EAGAIN) return 0;
    // An overrun (the node fell behind) loses audio; recover and go on.
    if (snd_pcm_recover(pcm(pcm_), static_cast<int>(n), 1) < 0) {
      throw std::runtime_error("ALSA capture on '" + device_ + "' failed: " + snd_strerror(static_cast<int>(n)));
    }
    start();
  }
}

}  // namespace vita::audio
