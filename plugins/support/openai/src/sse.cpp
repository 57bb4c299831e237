#include <vita_openai/sse.hpp>

namespace vita::openai {

void SseParser::feed(std::string_view bytes, const EventHandler& on_event) {
  for (char c : bytes) {
    if (c == '\n') {
      // "\r\n" split across two reads: the '\r' already ended the line.
      if (last_was_cr_) {
        last_was_cr_ = false;
        continue;
      }
      line(pending_, on_event);
      pending_.clear();
    } else if (c == '\r') {
      line(pending_, on_event);
      pending_.clear();
      last_was_cr_ = true;
      continue;
    } else {
      pending_.push_back(c);
    }
    last_was_cr_ = false;
  }
}

void SseParser::finish(const EventHandler& on_event) {
  if (!pending_.empty()) {
    line(pending_, on_event);
    pending_.clear();
  }
  dispatch(on_event);
}

void SseParser::line(std::string_view l, const EventHandler& on_event) {
  if (l.empty()) {
    dispatch(on_event);
    return;
  }
  if (l.front() == ':') return;  // comment, e.g. keep-alive pings
  const auto colon = l.find(':');
  const std::string_view field = l.substr(0, colon);
  std::string_view value = colon == std::string_view::npos ? std::string_view() : l.substr(colon + 1);
  if (!value.empty() && value.front() == ' ') value.remove_prefix(1);
  if (field != "data") return;  // event:, id:, retry: mean nothing to a completion stream
  if (has_data_) data_.push_back('\n');
  data_.append(value);
  has_data_ = true;
}

void SseParser::dispatch(const EventHandler& on_event) {
  if (!has_data_) return;
  std::string data;
  data.swap(data_);
  has_data_ = false;
  on_event(data);
}

}  // namespace vita::openai
