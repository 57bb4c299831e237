// An ALSA PCM stream, playback or capture, in interleaved float32. Opening names the device
// and ALSA's reason on failure, so plugins open at configure time and a missing device is a
// configure error.
#pragma once

#include <cstddef>
#include <string>

namespace vita::audio {

class AlsaStream {
 public:
  enum class Direction { playback, capture };

  // Throws std::runtime_error "cannot open ALSA <playback|capture> device '<name>': <reason>".
  AlsaStream(const std::string& device, Direction direction);
  ~AlsaStream();
  AlsaStream(const AlsaStream&) = delete;
  AlsaStream& operator=(const AlsaStream&) = delete;

  // Sets rate, channels and buffer length; ALSA converts where the hardware needs it. A no-op
  // when already set to these.
  void configure(int rate, int channels, int latency_ms);

  // Playback: blocks while the buffer is full; recovers from underruns.
  void write(const float* interleaved, std::size_t frames);
  // Playback: waits until everything written has been heard, then readies the next line.
  void drain();

  // Non-blocking playback, for a speaker that must stop mid-line (barge-in): writes what fits
  // in the buffer now and returns the frames written (0 when it is full).
  std::size_t write_some(const float* interleaved, std::size_t frames);
  // Frames written but not yet heard (ALSA's delay); 0 when the stream has run dry.
  std::size_t pending_frames();
  // Stops at once, discarding what has not been heard, and readies the next line.
  void drop();

  // Capture: starts the stream; then read() returns what has arrived, without waiting.
  void start();
  std::size_t read_available(float* interleaved, std::size_t max_frames);

  const std::string& device() const { return device_; }

 private:
  std::string device_;
  void* pcm_ = nullptr;  // snd_pcm_t*
  int rate_ = 0, channels_ = 0;
};

}  // namespace vita::audio
