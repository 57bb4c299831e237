// Server-sent events, data-only, as OpenAI-style servers stream completions: events are
// separated by a blank line, `data:` lines of one event are joined with "\n", comments
// (":...") and other fields are ignored. A network read may end anywhere, even inside a
// CRLF, so bytes are buffered until an event is complete.
#pragma once

#include <functional>
#include <string>
#include <string_view>

namespace vita::openai {

class SseParser {
 public:
  using EventHandler = std::function<void(const std::string& data)>;

  // Calls on_event for every event completed by these bytes, in order.
  void feed(std::string_view bytes, const EventHandler& on_event);
  // End of stream: an event still missing its blank line is delivered if it has data
  // (servers that close right after "data: [DONE]\n" are common enough to tolerate).
  void finish(const EventHandler& on_event);

 private:
  void line(std::string_view l, const EventHandler& on_event);
  void dispatch(const EventHandler& on_event);

  std::string pending_;  // bytes of an incomplete line
  std::string data_;     // data of the event being read
  bool has_data_ = false;
  bool last_was_cr_ = false;
};

}  // namespace vita::openai
