#include <vita_audio/vad.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace vita::audio {

VoiceActivityDetector::VoiceActivityDetector(int rate, VadOptions options) : rate_(rate), opt_(options) {
  if (rate < 8000) throw std::invalid_argument("vad: rate must be at least 8000 Hz, got " + std::to_string(rate));
  if (opt_.frame_ms < 10 || opt_.frame_ms > 30) throw std::invalid_argument("vad: frame_ms must be 10..30");
  const double high_hz = std::min(opt_.band_high_hz, 0.45 * rate);
  if (!(opt_.band_low_hz > 0 && opt_.band_low_hz < high_hz)) {
    throw std::invalid_argument("vad: need 0 < band_low_hz < band_high_hz (" + std::to_string(opt_.band_low_hz) + ", " +
                                std::to_string(high_hz) + " Hz at " + std::to_string(rate) + " Hz)");
  }
  frame_len_ = static_cast<std::size_t>(std::lround(rate * opt_.frame_ms / 1000.0));
  hp1_ = hp2_ = Biquad::high_pass(rate, opt_.band_low_hz);
  lp1_ = lp2_ = Biquad::low_pass(rate, high_hz);
  if (!(opt_.floor_window_s > 0)) throw std::invalid_argument("vad: floor_window_s must be positive");
  window_frames_ = static_cast<std::size_t>(std::max(1.0, std::round(opt_.floor_window_s * 1000.0 / opt_.frame_ms)));
  onset_frames_ = std::max(1, static_cast<int>(std::ceil(static_cast<double>(opt_.onset_ms) / opt_.frame_ms)));
  set_gated_onset_ms(opt_.gated_onset_ms);
  hangover_frames_ = std::max(1, static_cast<int>(std::ceil(static_cast<double>(opt_.hangover_ms) / opt_.frame_ms)));
}

void VoiceActivityDetector::set_gated_onset_ms(int ms) {
  opt_.gated_onset_ms = ms;
  gated_onset_frames_ =
      ms > 0 ? std::max(1, static_cast<int>(std::ceil(static_cast<double>(ms) / opt_.frame_ms))) : onset_frames_;
}

void VoiceActivityDetector::process(const float* mono, std::size_t count, std::vector<VadFrame>* frames,
                                    std::vector<VadEvent>& events) {
  for (std::size_t i = 0; i < count; ++i) {
    const double x = mono[i];
    const double b = lp2_.step(lp1_.step(hp2_.step(hp1_.step(x))));
    sum_all_ += x * x;
    sum_band_ += b * b;
    ++samples_seen_;
    if (++in_frame_ == frame_len_) end_frame(frames, events);
  }
}

void VoiceActivityDetector::end_frame(std::vector<VadFrame>* frames, std::vector<VadEvent>& events) {
  const double n = static_cast<double>(in_frame_);
  const double frame_s = n / rate_;
  const double end_s = now_s();
  const double start_s = end_s - frame_s;
  const double energy_db = 10.0 * std::log10(sum_all_ / n + 1e-12);
  const double ratio = sum_all_ > 1e-20 ? std::min(1.0, sum_band_ / sum_all_) : 0.0;
  sum_all_ = sum_band_ = 0.0;
  in_frame_ = 0;

  // Sliding minimum over the window: a deque of candidates whose energies increase.
  while (!minima_.empty() && minima_.back().second >= energy_db) minima_.pop_back();
  minima_.emplace_back(frame_index_, energy_db);
  while (minima_.front().first + static_cast<std::int64_t>(window_frames_) <= frame_index_) minima_.pop_front();
  ++frame_index_;
  floor_db_ = minima_.front().second;

  const bool speech_frame =
      energy_db > std::max({floor_db_ + opt_.margin_db, opt_.min_energy_db, gate_db_}) && ratio >= opt_.min_band_ratio;

  if (!in_speech_) {
    if (speech_frame) {
      if (speech_run_++ == 0) run_start_s_ = start_s;
      if (speech_run_ >= (std::isfinite(gate_db_) ? gated_onset_frames_ : onset_frames_)) {
        in_speech_ = true;
        segment_start_s_ = run_start_s_;
        last_speech_end_s_ = end_s;
        silence_run_ = 0;
        events.push_back({VadEvent::Type::speech_start, segment_start_s_, segment_start_s_, 0.0});
      }
    } else {
      speech_run_ = 0;
    }
  } else if (speech_frame) {
    last_speech_end_s_ = end_s;
    silence_run_ = 0;
  } else if (++silence_run_ >= hangover_frames_) {
    in_speech_ = false;
    speech_run_ = 0;
    events.push_back(
        {VadEvent::Type::speech_end, last_speech_end_s_, segment_start_s_, last_speech_end_s_ - segment_start_s_});
  }
  if (frames) frames->push_back({start_s, energy_db, floor_db_, ratio, speech_frame, in_speech_});
}

double VoiceActivityDetector::settled_s() const {
  if (in_speech_) return last_speech_end_s_;
  if (speech_run_ > 0) return run_start_s_;
  return static_cast<double>(samples_seen_ - static_cast<std::int64_t>(in_frame_)) / rate_;
}

void VoiceActivityDetector::finish(std::vector<VadEvent>& events) {
  if (in_speech_) {
    in_speech_ = false;
    events.push_back(
        {VadEvent::Type::speech_end, last_speech_end_s_, segment_start_s_, last_speech_end_s_ - segment_start_s_});
  }
  speech_run_ = silence_run_ = 0;
}

void downmix(const float* interleaved, std::size_t frames, int channels, std::vector<float>& mono) {
  mono.resize(frames);
  if (channels == 1) {
    std::copy(interleaved, interleaved + frames, mono.begin());
    return;
  }
  const float scale = 1.0f / static_cast<float>(channels);
  for (std::size_t f = 0; f < frames; ++f) {
    float sum = 0.0f;
    for (int c = 0; c < channels; ++c)
      sum += interleaved[f * static_cast<std::size_t>(channels) + static_cast<std::size_t>(c)];
    mono[f] = sum * scale;
  }
}

}  // namespace vita::audio
