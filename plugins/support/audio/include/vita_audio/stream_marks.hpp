// Marks carried inside an `audio` message body, beside the AudioChunk fields (docs/messages.md):
//   "end": true        the last chunk of the utterance named by "utterance", or, without one,
//                      of the whole stream (a file's end)
//   "utterance": "id"  which utterance the chunk belongs to (TTS -> speaker)
//   "line": {text, kind}  on a line's end mark: the line the utterance said and its meta.kind,
//                      which the speaker's `spoken` event reports as the session protocol asks
// In-band, so a mark always arrives after the chunks before it: a second port would not keep
// that order.
#pragma once

#include <vita/message.hpp>

#include <string>

namespace vita::audio {

struct StreamMark {
  bool end = false;
  std::string utterance;  // "" when not given
};

inline StreamMark read_mark(const Message& m) {
  StreamMark mark;
  const nlohmann::json& body = m.body.json();
  if (auto it = body.find("end"); it != body.end() && it->is_boolean()) mark.end = it->get<bool>();
  if (auto it = body.find("utterance"); it != body.end() && it->is_string()) mark.utterance = it->get<std::string>();
  return mark;
}

inline void write_mark(Message& m, const StreamMark& mark) {
  if (mark.end) m.body.edit()["end"] = true;
  if (!mark.utterance.empty()) m.body.edit()["utterance"] = mark.utterance;
}

// The "line" beside an end mark: {text, kind}, or null.
inline nlohmann::json read_line(const Message& m) {
  const nlohmann::json& body = m.body.json();
  auto it = body.find("line");
  return it != body.end() && it->is_object() ? *it : nlohmann::json();
}

inline void write_line(Message& m, const nlohmann::json& line) {
  if (line.is_object()) m.body.edit()["line"] = line;
}

}  // namespace vita::audio
