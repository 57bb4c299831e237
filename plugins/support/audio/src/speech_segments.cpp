#include <vita_audio/speech_segments.hpp>
#include <vita_audio/stream_marks.hpp>

#include <vita/messages.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace vita::audio {

void SpeechAudio::add(const float* interleaved, std::size_t frames, int channels, int rate) {
  if (frames == 0) return;
  if (!resampler_) {
    resampler_.emplace(rate, rate_, 1);
  } else if (resampler_->in_rate() != rate) {
    throw std::runtime_error("the audio's rate changed mid-stream from " + std::to_string(resampler_->in_rate()) +
                             " to " + std::to_string(rate) + " Hz");
  }
  mono_.assign(frames, 0.0f);
  for (std::size_t i = 0; i < frames; ++i) {
    float sum = 0;
    for (int ch = 0; ch < channels; ++ch)
      sum += interleaved[i * static_cast<std::size_t>(channels) + static_cast<std::size_t>(ch)];
    mono_[i] = sum / static_cast<float>(channels);
  }
  resampled_.clear();
  resampler_->process(mono_.data(), mono_.size(), resampled_);
  append(resampled_);
}

void SpeechAudio::flush() {
  if (!resampler_) return;
  resampled_.clear();
  resampler_->flush(resampled_);
  append(resampled_);
}

void SpeechAudio::append(const std::vector<float>& samples) {
  for (float s : samples) pcm_.push_back(static_cast<std::int16_t>(std::lround(std::clamp(s, -1.0f, 1.0f) * 32767.0f)));
}

std::int64_t SpeechAudio::sample_at(double t_s) const { return static_cast<std::int64_t>(std::llround(t_s * rate_)); }

void SpeechAudio::copy(std::int64_t from, std::int64_t to, std::vector<std::int16_t>& out) const {
  from = std::max(from, begin());
  to = std::min(to, end());
  out.clear();
  if (to <= from) return;
  out.assign(pcm_.begin() + static_cast<std::ptrdiff_t>(from - start_),
             pcm_.begin() + static_cast<std::ptrdiff_t>(to - start_));
}

void SpeechAudio::trim(std::int64_t needed_from) {
  const std::int64_t keep_from = std::min(needed_from, end() - keep_);
  if (keep_from <= start_) return;
  const auto drop =
      static_cast<std::size_t>(std::min<std::int64_t>(keep_from - start_, static_cast<std::int64_t>(pcm_.size())));
  pcm_.erase(pcm_.begin(), pcm_.begin() + static_cast<std::ptrdiff_t>(drop));
  start_ += static_cast<std::int64_t>(drop);
}

void SegmentQueue::on_vad_event(const std::string& label, double t_s, double start_s, double audio_end_s,
                                bool final_mark) {
  if (label == "settled") {
    settled_s_ = std::max(settled_s_, t_s);
    vad_ended_ = vad_ended_ || final_mark;
  } else if (label == "speech_start") {
    // After the audio's end there is no more audio to wait for: the segment ends there.
    std::optional<double> end;
    if (stream_ended_) end = std::max(t_s, audio_end_s);
    pending_.push_back(SpeechSegment{t_s, end, stream_ended_});
  } else if (label == "speech_end") {
    if (!pending_.empty() && (!pending_.back().end_s || pending_.back().cut_by_stream_end)) {
      // The VAD's own end of the speech (also of speech the stream's end had cut).
      pending_.back().end_s = t_s;
      pending_.back().cut_by_stream_end = false;
    } else if (t_s > decoded_until_s_ + 1e-6) {
      // A speech_end whose start was missed (the node started mid-speech) still names its span.
      pending_.push_back(SpeechSegment{start_s, t_s, false});
    }
    // Otherwise: speech transcribed already, up to where the audio ended.
  }
}

void SegmentQueue::end_of_stream(double audio_end_s) {
  stream_ended_ = true;
  for (auto& s : pending_)
    if (!s.end_s) {
      s.end_s = audio_end_s;
      s.cut_by_stream_end = true;
    }
}

void SegmentQueue::pop(double end_s) {
  pending_.pop_front();
  decoded_until_s_ = end_s;
}

void declare_segment_contract(vita::Contract& c, const std::string& verb) {
  c.input("audio", "audio", "The coachee's audio, the same stream detector.vad reads (any rate; resampled)");
  c.input("vad", "event",
          "detector.vad's `events`: speech_start {t_s} opens a segment, speech_end {t_s} closes it, settled {t_s} says "
          "how far an open segment may be " +
              verb);
  c.param("pre_roll_ms", vita::ParamType::integer, "Audio before the VAD's onset that is " + verb + " too")
      .def(200)
      .range(0, 1000);
  c.param("post_roll_ms", vita::ParamType::integer, "Audio after the VAD's end of speech that is " + verb + " too")
      .def(150)
      .range(0, 1000);
  c.param("max_segment_s", vita::ParamType::number, "A longer segment is " + verb + " in pieces of this length")
      .def(30.0)
      .range(1, 600);
  c.param("buffer_s", vita::ParamType::number, "Audio kept for segments whose events come late")
      .def(30.0)
      .range(1, 600);
}

SegmentSettings read_segment_settings(const vita::Params& p) {
  SegmentSettings s;
  s.pre_roll_s = static_cast<double>(p.get<long long>("pre_roll_ms")) / 1000.0;
  s.post_roll_s = static_cast<double>(p.get<long long>("post_roll_ms")) / 1000.0;
  s.max_segment_s = p.get<double>("max_segment_s");
  s.buffer_s = p.get<double>("buffer_s");
  return s;
}

void RecogniserInput::take(const Input& in) {
  if (in.port == "vad") {
    const auto e = msg::Event::from_message(in.message);
    const double t = e.data.value("t_s", 0.0);
    segments.on_vad_event(e.label, t, e.data.value("start_s", t), audio.end_s(), e.data.value("end", false));
    if (audio_ended_ && segments.vad_ended()) end_of_stream();
    return;
  }
  const auto chunk = msg::AudioChunk::from_message(in.message);
  try {
    audio.add(chunk.samples.data(), chunk.frames(), chunk.channels, chunk.rate);
  } catch (const std::exception& e) {
    throw std::runtime_error("audio from " + in.message.header.source + ": " + e.what());
  }
  const auto mark = read_mark(in.message);
  if (mark.end && mark.utterance.empty()) {
    audio_ended_ = true;
    if (!flushed_) {
      audio.flush();
      flushed_ = true;
    }
    if (segments.vad_ended()) end_of_stream();
  }
}

void RecogniserInput::end_of_stream() {
  if (!flushed_) {
    audio.flush();
    flushed_ = true;
  }
  segments.end_of_stream(audio.end_s());
}

}  // namespace vita::audio
