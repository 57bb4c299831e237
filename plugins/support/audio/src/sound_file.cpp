#include <vita_audio/sound_file.hpp>

#include <sndfile.h>

#include <stdexcept>
#include <system_error>

namespace vita::audio {

namespace {

std::string describe_format(int format) {
  SF_FORMAT_INFO info{};
  info.format = format & SF_FORMAT_TYPEMASK;
  if (sf_command(nullptr, SFC_GET_FORMAT_INFO, &info, sizeof info) == 0 && info.name) return info.name;
  return "unknown format";
}

}  // namespace

SoundFileReader::SoundFileReader(const std::filesystem::path& file) : file_(file) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) throw std::runtime_error(file.string() + ": no such file");
  if (std::filesystem::is_directory(file, ec)) throw std::runtime_error(file.string() + ": is a directory");
  SF_INFO info{};
  SNDFILE* sf = sf_open(file.c_str(), SFM_READ, &info);
  if (!sf) throw std::runtime_error(file.string() + ": cannot read as a sound file: " + sf_strerror(nullptr));
  handle_ = sf;
  rate_ = info.samplerate;
  channels_ = info.channels;
  frames_ = info.frames;
  format_name_ = describe_format(info.format);
  // Integer files are scaled to [-1, 1]; float files are taken as they are.
  sf_command(sf, SFC_SET_NORM_FLOAT, nullptr, SF_TRUE);
  if (rate_ <= 0 || channels_ <= 0) {
    sf_close(sf);
    handle_ = nullptr;
    throw std::runtime_error(file.string() + ": invalid rate or channel count in the header");
  }
}

SoundFileReader::~SoundFileReader() {
  if (handle_) sf_close(static_cast<SNDFILE*>(handle_));
}

std::size_t SoundFileReader::read(float* interleaved, std::size_t max_frames) {
  const sf_count_t n = sf_readf_float(static_cast<SNDFILE*>(handle_), interleaved, static_cast<sf_count_t>(max_frames));
  if (n < 0) throw std::runtime_error(file_.string() + ": read failed: " + sf_strerror(static_cast<SNDFILE*>(handle_)));
  return static_cast<std::size_t>(n);
}

void SoundFileReader::rewind() {
  if (sf_seek(static_cast<SNDFILE*>(handle_), 0, SEEK_SET) < 0) {
    throw std::runtime_error(file_.string() +
                             ": cannot seek back to the start: " + sf_strerror(static_cast<SNDFILE*>(handle_)));
  }
}

SoundData read_sound_file(const std::filesystem::path& file) {
  SoundFileReader reader(file);
  SoundData data;
  data.rate = reader.rate();
  data.channels = reader.channels();
  data.samples.resize(static_cast<std::size_t>(reader.frames()) * static_cast<std::size_t>(data.channels));
  const std::size_t n = reader.read(data.samples.data(), static_cast<std::size_t>(reader.frames()));
  data.samples.resize(n * static_cast<std::size_t>(data.channels));
  return data;
}

SoundFileWriter::SoundFileWriter(const std::filesystem::path& file, int rate, int channels, SampleEncoding encoding)
    : file_(file), channels_(channels) {
  SF_INFO info{};
  info.samplerate = rate;
  info.channels = channels;
  const bool flac = file.extension() == ".flac";
  if (flac) {
    info.format = SF_FORMAT_FLAC | SF_FORMAT_PCM_16;
  } else {
    info.format = SF_FORMAT_WAV | (encoding == SampleEncoding::float32 ? SF_FORMAT_FLOAT : SF_FORMAT_PCM_16);
  }
  if (!sf_format_check(&info)) {
    throw std::runtime_error(file.string() + ": libsndfile cannot write " + std::to_string(channels) + " channels at " +
                             std::to_string(rate) + " Hz in this format");
  }
  SNDFILE* sf = sf_open(file.c_str(), SFM_WRITE, &info);
  if (!sf) throw std::runtime_error(file.string() + ": cannot create: " + sf_strerror(nullptr));
  handle_ = sf;
  // Samples just outside [-1, 1] are clipped rather than wrapped round in 16-bit files.
  sf_command(sf, SFC_SET_CLIPPING, nullptr, SF_TRUE);
}

SoundFileWriter::~SoundFileWriter() {
  if (handle_) sf_close(static_cast<SNDFILE*>(handle_));
}

void SoundFileWriter::write(const float* interleaved, std::size_t frames) {
  if (!handle_) throw std::runtime_error(file_.string() + ": already closed");
  const sf_count_t n = sf_writef_float(static_cast<SNDFILE*>(handle_), interleaved, static_cast<sf_count_t>(frames));
  if (n != static_cast<sf_count_t>(frames)) {
    throw std::runtime_error(file_.string() + ": write failed: " + sf_strerror(static_cast<SNDFILE*>(handle_)));
  }
  written_ += n;
}

void SoundFileWriter::close() {
  if (!handle_) return;
  const int rc = sf_close(static_cast<SNDFILE*>(handle_));
  handle_ = nullptr;
  if (rc != 0) throw std::runtime_error(file_.string() + ": closing failed: " + sf_error_number(rc));
}

void write_sound_file(const std::filesystem::path& file, const SoundData& data, SampleEncoding encoding) {
  SoundFileWriter w(file, data.rate, data.channels, encoding);
  w.write(data.samples.data(), data.frames());
  w.close();
}

}  // namespace vita::audio
