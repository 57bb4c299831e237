// Audio as bytes, both ways: a WAV file in memory for a server that wants one (what
// detector.stt_openai uploads), and a decoder for audio that a server sends back while it is
// still arriving (actuator.tts_openai): OpenAI's "pcm" (headerless 16-bit little-endian
// samples, 24 kHz mono) or a WAV file, whose header a streaming server may send with an
// unknown length (0 or 0xFFFFFFFF in the RIFF and data sizes).
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace vita::audio {

// A 16-bit PCM WAV file of interleaved samples.
std::string wav_bytes(const std::int16_t* samples, std::size_t count, int rate, int channels = 1);
inline std::string wav_bytes(const std::vector<std::int16_t>& samples, int rate, int channels = 1) {
  return wav_bytes(samples.data(), samples.size(), rate, channels);
}

class EncodedAudioDecoder {
 public:
  enum class Format { pcm16, wav };
  // For pcm16 the rate and channels are given; a WAV file says its own.
  explicit EncodedAudioDecoder(Format format, int pcm_rate = 24000, int pcm_channels = 1);

  // Decodes what these bytes complete, appending interleaved samples in [-1, 1] to `out`.
  // Bytes may end anywhere: inside a sample, a frame or the header. Throws
  // std::runtime_error for a WAV that is not RIFF/WAVE, or whose samples are neither 16-bit
  // PCM nor 32-bit float.
  void feed(std::string_view bytes, std::vector<float>& out);

  // Whether rate() and channels() are known yet (a WAV's after its fmt chunk).
  bool format_known() const { return rate_ > 0; }
  int rate() const { return rate_; }
  int channels() const { return channels_; }
  // The stream ended: "" when it ended cleanly, else what was left incomplete.
  std::string unfinished() const;
  std::size_t samples_decoded() const { return decoded_; }

 private:
  bool parse_header();  // true once the data chunk has begun
  void decode_samples(std::vector<float>& out);

  Format format_;
  int rate_ = 0, channels_ = 0;
  bool float_samples_ = false;
  bool in_data_ = false;
  std::uint64_t data_left_ = 0;  // bytes of the data chunk still to come (known length only)
  bool data_length_known_ = false;
  std::string pending_;  // bytes not yet decoded
  std::size_t decoded_ = 0;
};

}  // namespace vita::audio
