#include <vita_audio/speech_out.hpp>
#include <vita_audio/stream_marks.hpp>

#include <algorithm>
#include <cmath>

namespace vita::audio {

LineJoiner::Line& LineJoiner::piece(const std::string& line, bool final) {
  if (line.empty() || line != open_line_) {
    current_ = Line{};
    current_.utterance = line.empty() ? prefix_ + std::to_string(++count_) : line;
  }
  open_line_ = final ? std::string() : line;
  return current_;
}

LineJoiner::Line& LineJoiner::add(const LineToSay& say) {
  Line& line = piece(say.line, say.final);
  line.text += (line.text.empty() || say.text.empty() ? "" : " ") + say.text;
  if (!say.kind.empty()) line.kind = say.kind;
  return line;
}

std::pair<std::string, bool> LineJoiner::line_of(const msg::Utterance& u) {
  std::string line;
  bool final = true;
  if (auto it = u.meta.find("line"); it != u.meta.end() && it->is_string()) line = it->get<std::string>();
  if (auto it = u.meta.find("final"); it != u.meta.end() && it->is_boolean()) final = it->get<bool>();
  return {line, final};
}

std::optional<LineToSay> line_to_say(const Input& in) {
  if (in.port == "text") {
    auto text = msg::Text::from_message(in.message);
    if (!text.is_final) return std::nullopt;
    return LineToSay{std::move(text.text), "", true, ""};
  }
  const auto u = msg::Utterance::from_message(in.message);
  auto [line, final] = LineJoiner::line_of(u);
  std::string kind;
  if (auto it = u.meta.find("kind"); u.meta.is_object() && it != u.meta.end() && it->is_string())
    kind = it->get<std::string>();
  return LineToSay{u.text, std::move(line), final, std::move(kind)};
}

ChunkedAudioOut::Publish ChunkedAudioOut::to_port(Context& ctx, std::string utterance, nlohmann::json said,
                                                  std::string port) {
  return [&ctx, utterance = std::move(utterance), said = std::move(said), port = std::move(port)](
             std::vector<float> samples, int rate, int channels, bool end) {
    msg::AudioChunk chunk;
    chunk.rate = rate;
    chunk.channels = channels;
    chunk.samples = std::move(samples);
    auto m = chunk.to_message();
    write_mark(m, {end, utterance});
    if (end) write_line(m, said);
    ctx.publish(port, std::move(m));
  };
}

void ChunkedAudioOut::begin(int native_rate, int channels) {
  channels_ = channels;
  out_rate_ = out_rate_setting_ > 0 ? out_rate_setting_ : native_rate;
  resampler_.reset();
  if (out_rate_ != native_rate) resampler_.emplace(native_rate, out_rate_, channels);
  pending_.clear();
  frames_out_ = 0;
  begun_ = true;
  last_rate_ = out_rate_;
}

void ChunkedAudioOut::add(const float* interleaved, std::size_t count, const Publish& publish) {
  if (resampler_) {
    resampler_->process(interleaved, count / static_cast<std::size_t>(channels_), pending_);
  } else {
    pending_.insert(pending_.end(), interleaved, interleaved + count);
  }
  publish_ready(false, false, publish);
}

double ChunkedAudioOut::finish(bool end_of_line, const Publish& publish) {
  if (resampler_) resampler_->flush(pending_);
  publish_ready(true, end_of_line, publish);
  begun_ = false;
  return out_rate_ > 0 ? static_cast<double>(frames_out_) / out_rate_ : 0.0;
}

void ChunkedAudioOut::end_without_audio(const Publish& publish, int fallback_rate) {
  const int rate = last_rate_ > 0 ? last_rate_ : (out_rate_setting_ > 0 ? out_rate_setting_ : fallback_rate);
  publish({}, rate, channels_, true);
}

void ChunkedAudioOut::publish_ready(bool at_end, bool end_of_line, const Publish& publish) {
  const auto per_chunk = static_cast<std::size_t>(std::max(1L, std::lround(out_rate_ * chunk_ms_ / 1000.0))) *
                         static_cast<std::size_t>(channels_);
  std::size_t at = 0;
  while (pending_.size() - at >= per_chunk || (at_end && at < pending_.size())) {
    const std::size_t n = std::min(per_chunk, pending_.size() - at);
    const bool last_chunk = at_end && at + n >= pending_.size();
    publish(std::vector<float>(pending_.begin() + static_cast<std::ptrdiff_t>(at),
                               pending_.begin() + static_cast<std::ptrdiff_t>(at + n)),
            out_rate_, channels_, end_of_line && last_chunk);
    frames_out_ += n / static_cast<std::size_t>(channels_);
    at += n;
  }
  pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(at));
  if (at_end && end_of_line && at == 0) publish({}, out_rate_, channels_, true);  // no audio left: the mark alone
}

}  // namespace vita::audio
