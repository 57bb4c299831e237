// Reading and writing sound files with libsndfile (WAV, FLAC and whatever else it reads).
// Every failure is a std::runtime_error naming the file and libsndfile's reason.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace vita::audio {

class SoundFileReader {
 public:
  explicit SoundFileReader(const std::filesystem::path& file);
  ~SoundFileReader();
  SoundFileReader(const SoundFileReader&) = delete;
  SoundFileReader& operator=(const SoundFileReader&) = delete;

  int rate() const { return rate_; }
  int channels() const { return channels_; }
  std::int64_t frames() const { return frames_; }
  std::string format_name() const { return format_name_; }

  // Reads up to `max_frames` interleaved frames as floats in [-1, 1]; returns the frames read
  // (0 at the end of the file).
  std::size_t read(float* interleaved, std::size_t max_frames);
  void rewind();

 private:
  std::filesystem::path file_;
  void* handle_ = nullptr;  // SNDFILE*
  int rate_ = 0, channels_ = 0;
  std::int64_t frames_ = 0;
  std::string format_name_;
};

// Whole-file convenience for tests and tools.
struct SoundData {
  int rate = 0;
  int channels = 0;
  std::vector<float> samples;  // interleaved
  std::size_t frames() const { return channels > 0 ? samples.size() / static_cast<std::size_t>(channels) : 0; }
};
SoundData read_sound_file(const std::filesystem::path& file);

enum class SampleEncoding { pcm16, float32 };

class SoundFileWriter {
 public:
  // The container follows the extension: .wav (default) or .flac (always 16-bit PCM).
  SoundFileWriter(const std::filesystem::path& file, int rate, int channels,
                  SampleEncoding encoding = SampleEncoding::pcm16);
  ~SoundFileWriter();
  SoundFileWriter(const SoundFileWriter&) = delete;
  SoundFileWriter& operator=(const SoundFileWriter&) = delete;

  void write(const float* interleaved, std::size_t frames);
  // Finishes the header; the destructor closes too, but cannot report a failure.
  void close();
  std::int64_t frames_written() const { return written_; }
  const std::filesystem::path& path() const { return file_; }

 private:
  std::filesystem::path file_;
  void* handle_ = nullptr;
  int channels_ = 0;
  std::int64_t written_ = 0;
};

void write_sound_file(const std::filesystem::path& file, const SoundData& data,
                      SampleEncoding encoding = SampleEncoding::pcm16);

}  // namespace vita::audio
