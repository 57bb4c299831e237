#include <vita_audio/encoded_audio.hpp>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace vita::audio {

namespace {

void put_u16(std::string& s, std::uint16_t v) {
  s += static_cast<char>(v & 0xff);
  s += static_cast<char>(v >> 8);
}
void put_u32(std::string& s, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) s += static_cast<char>((v >> (8 * i)) & 0xff);
}
std::uint32_t get_u32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s[at + static_cast<std::size_t>(i)]);
  return v;
}
std::uint16_t get_u16(const std::string& s, std::size_t at) {
  return static_cast<std::uint16_t>(static_cast<unsigned char>(s[at]) | (static_cast<unsigned char>(s[at + 1]) << 8));
}

}  // namespace

std::string wav_bytes(const std::int16_t* samples, std::size_t count, int rate, int channels) {
  const auto data_bytes = static_cast<std::uint32_t>(count * 2);
  const auto block = static_cast<std::uint16_t>(2 * channels);
  std::string w = "RIFF";
  w.reserve(44 + data_bytes);
  put_u32(w, 36 + data_bytes);
  w += "WAVEfmt ";
  put_u32(w, 16);
  put_u16(w, 1);  // PCM
  put_u16(w, static_cast<std::uint16_t>(channels));
  put_u32(w, static_cast<std::uint32_t>(rate));
  put_u32(w, static_cast<std::uint32_t>(rate) * block);
  put_u16(w, block);
  put_u16(w, 16);
  w += "data";
  put_u32(w, data_bytes);
  for (std::size_t i = 0; i < count; ++i) put_u16(w, static_cast<std::uint16_t>(samples[i]));
  return w;
}

EncodedAudioDecoder::EncodedAudioDecoder(Format format, int pcm_rate, int pcm_channels) : format_(format) {
  if (format_ == Format::pcm16) {
    if (pcm_rate <= 0 || pcm_channels <= 0)
      throw std::invalid_argument("pcm16 needs a positive rate and channel count");
    rate_ = pcm_rate;
    channels_ = pcm_channels;
    in_data_ = true;
  }
}

void EncodedAudioDecoder::feed(std::string_view bytes, std::vector<float>& out) {
  if (!in_data_) {
    pending_.append(bytes);
    if (!parse_header()) return;
  } else if (data_length_known_) {
    const auto take = static_cast<std::size_t>(std::min<std::uint64_t>(bytes.size(), data_left_));
    pending_.append(bytes.substr(0, take));
    data_left_ -= take;  // anything after the data chunk (a LIST chunk at the end) is not audio
  } else {
    pending_.append(bytes);
  }
  decode_samples(out);
}

// RIFF/WAVE: a 12-byte file header, then chunks of {id, size, bytes (padded to even)}; the
// samples are the "data" chunk, described by the "fmt " chunk before it.
bool EncodedAudioDecoder::parse_header() {
  if (pending_.size() < 12) return false;
  if (pending_.compare(0, 4, "RIFF") != 0 || pending_.compare(8, 4, "WAVE") != 0)
    throw std::runtime_error("the audio is not a WAV file (no RIFF/WAVE header)");
  std::size_t at = 12;
  while (pending_.size() >= at + 8) {
    const std::string id = pending_.substr(at, 4);
    const std::uint32_t size = get_u32(pending_, at + 4);
    if (id == "data") {
      if (rate_ == 0) throw std::runtime_error("the WAV file's data chunk comes before its fmt chunk");
      pending_.erase(0, at + 8);
      in_data_ = true;
      // Streaming servers cannot know the length when they send the header.
      data_length_known_ = size != 0 && size != 0xffffffffu;
      data_left_ = size;
      if (data_length_known_ && pending_.size() > data_left_) pending_.resize(static_cast<std::size_t>(data_left_));
      if (data_length_known_) data_left_ -= pending_.size();
      return true;
    }
    const std::size_t padded = size + (size & 1u);
    if (pending_.size() < at + 8 + padded) return false;  // wait for the whole chunk
    if (id == "fmt ") {
      if (size < 16)
        throw std::runtime_error("the WAV file's fmt chunk is " + std::to_string(size) + " bytes, not at least 16");
      std::uint16_t tag = get_u16(pending_, at + 8);
      const std::uint16_t channels = get_u16(pending_, at + 10);
      const std::uint32_t rate = get_u32(pending_, at + 12);
      const std::uint16_t bits = get_u16(pending_, at + 22);
      if (tag == 0xfffe && size >= 40) tag = get_u16(pending_, at + 8 + 24);  // WAVE_FORMAT_EXTENSIBLE's sub-format
      if (channels == 0 || rate == 0) throw std::runtime_error("the WAV file says 0 channels or a rate of 0");
      if (tag == 1 && bits == 16) {
        float_samples_ = false;
      } else if (tag == 3 && bits == 32) {
        float_samples_ = true;
      } else {
        throw std::runtime_error("the WAV file's samples are format " + std::to_string(tag) + " with " +
                                 std::to_string(bits) + " bits; only 16-bit PCM and 32-bit float are read");
      }
      channels_ = channels;
      rate_ = static_cast<int>(rate);
    }
    at += 8 + padded;
  }
  return false;
}

void EncodedAudioDecoder::decode_samples(std::vector<float>& out) {
  const std::size_t width = float_samples_ ? 4 : 2;
  // Whole frames only, so every call hands on complete frames of all channels.
  const std::size_t frame = width * static_cast<std::size_t>(channels_);
  const std::size_t usable = pending_.size() / frame * frame;
  out.reserve(out.size() + usable / width);
  for (std::size_t at = 0; at < usable; at += width) {
    if (float_samples_) {
      float v;
      const std::uint32_t bits = get_u32(pending_, at);
      std::memcpy(&v, &bits, sizeof v);
      out.push_back(v);
    } else {
      out.push_back(static_cast<float>(static_cast<std::int16_t>(get_u16(pending_, at))) / 32768.0f);
    }
  }
  decoded_ += usable / width;
  pending_.erase(0, usable);
}

std::string EncodedAudioDecoder::unfinished() const {
  if (!in_data_) return pending_.empty() ? "no audio arrived" : "the WAV header was cut off";
  if (data_length_known_ && data_left_ > 0)
    return "the WAV data ended " + std::to_string(data_left_) + " bytes short of its stated length";
  if (!pending_.empty())
    return "the audio ended inside a sample frame (" + std::to_string(pending_.size()) + " bytes left)";
  return {};
}

}  // namespace vita::audio
