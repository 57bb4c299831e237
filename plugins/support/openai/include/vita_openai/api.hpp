// The OpenAI-compatible HTTP API as both plugins use it: where to send (Endpoint, with
// OpenAI, Azure and keyless local servers), what to send (chat and moderation bodies), and
// how to read what comes back, including every way it can fail, as one-line reasons that
// never contain the API key.
#pragma once

#include <vita_http/client.hpp>

#include <nlohmann/json.hpp>

#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace vita::openai {

// A bad parameter; `key` names it, so plugins can rethrow it as vita::ConfigError.
class SettingError : public std::runtime_error {
 public:
  SettingError(std::string key, const std::string& what) : std::runtime_error(what), key_(std::move(key)) {}
  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

enum class Auth { bearer, api_key, none };  // Authorization: Bearer / Azure's api-key / nothing

struct EndpointSettings {
  std::string base_url;  // e.g. https://api.openai.com/v1
  std::string auth = "bearer";
  std::string api_key_env;  // the NAME of the variable holding the key; "" = no key
  std::string api_version;  // Azure: appended as ?api-version=...
};

class Endpoint {
 public:
  // Reads the key from the environment. Throws SettingError naming the parameter (and the
  // variable, never its value) when something is missing or malformed.
  explicit Endpoint(const EndpointSettings& settings);

  std::string url(std::string_view path) const;  // path like "/chat/completions"
  std::vector<std::pair<std::string, std::string>> headers() const;
  // Removes the key (and anything that looks like an OpenAI key) from text that came back
  // from the server or the network layer before it is logged or put in a record.
  std::string redact(std::string text) const;
  const std::string& base_url() const { return base_url_; }
  bool has_key() const { return !key_.empty(); }

 private:
  std::string base_url_;
  std::string api_version_;
  Auth auth_ = Auth::bearer;
  std::string key_;
};

// Why a reply was not usable, or empty when it was: status and the server's error message,
// or the transport problem. Already redacted.
std::string describe_failure(const http::Response& response, const Endpoint& endpoint);

// The HTTP client's settings for these APIs: a cloud API may be behind the lab's proxy (a
// server on this machine never is), and a reply may be a long stream of events.
http::Options http_options();

struct ChatMessage {
  std::string role;  // system | user | assistant
  std::string content;
};

struct ChatSettings {
  std::string model = "gpt-3.5-turbo";
  double temperature = 0.9;
  int max_tokens = 150;
  std::string max_tokens_field = "max_tokens";  // or max_completion_tokens (newer OpenAI models)
  double presence_penalty = 0.6;
  std::optional<double> top_p;
  std::optional<long long> seed;
  bool stream = true;
};

nlohmann::json chat_request(const ChatSettings& settings, const std::vector<ChatMessage>& messages);

// choices[0].message.content of a chat.completion body; throws std::runtime_error saying
// what is missing when the body is not one.
struct ChatReply {
  std::string text;
  std::string finish_reason;
};
ChatReply parse_chat_reply(std::string_view body);

// Follows a streamed completion event by event. `on_text` receives each content fragment.
class ChatStream {
 public:
  // One SSE event's data. Throws std::runtime_error for a chunk that is not JSON, carries
  // an error object, or has no usable shape.
  void event(const std::string& data, const std::function<void(std::string_view)>& on_text);
  bool done() const { return done_; }  // [DONE] seen
  bool finished() const { return done_ || !finish_reason_.empty(); }
  const std::string& finish_reason() const { return finish_reason_; }
  std::size_t chunks() const { return chunks_; }

 private:
  bool done_ = false;
  std::string finish_reason_;
  std::size_t chunks_ = 0;
};

// Moderation: our four categories from OpenAI's thirteen.
struct ModerationScores {
  bool api_flagged = false;
  double self_harm = 0, violence = 0, sexual = 0, harassment_hate = 0;
  std::vector<std::string> api_flagged_categories;  // ours, from the API's boolean map
};
nlohmann::json moderation_request(const std::string& model, const std::string& text);
// results[0] of a moderation body; throws std::runtime_error when the body is not one.
ModerationScores parse_moderation_reply(std::string_view body);
// "self-harm/intent" -> "self_harm", "hate/threatening" -> "harassment_hate"; "" if unmapped.
std::string our_category(std::string_view openai_category);

// multipart/form-data (RFC 7578) for /audio/transcriptions: text fields and one file.
struct FormField {
  std::string name, value;
  std::string filename;      // set for a file part
  std::string content_type;  // e.g. audio/wav; for a file part
};
struct MultipartForm {
  std::string content_type;  // multipart/form-data; boundary=...
  std::string body;
};
// The boundary is chosen so that it occurs in none of the values.
MultipartForm multipart_form(const std::vector<FormField>& fields);

// A /audio/transcriptions reply: `json` ({text}) or `verbose_json` ({text, language, duration,
// segments [{start, end, text, avg_logprob, no_speech_prob}], words [{word, start, end}]}).
// Throws std::runtime_error saying what is missing when the body is neither.
struct TranscriptionWord {
  std::string word;
  double start_s = 0, end_s = 0;
};
struct Transcription {
  std::string text;                  // leading and trailing spaces removed
  std::optional<double> confidence;  // exp(mean of the segments' avg_logprob), when given
  std::vector<TranscriptionWord> words;
};
Transcription parse_transcription_reply(std::string_view body);

// /audio/speech: the request body (CreateSpeechRequest). `instructions` and stream_format
// "sse" are sent only when set, since tts-1 and tts-1-hd refuse them.
struct SpeechSettings {
  std::string model = "tts-1";
  std::string voice = "alloy";
  std::string response_format = "pcm";  // pcm (24 kHz, 16-bit, mono) or wav
  double speed = 1.0;
  std::string instructions;
  std::string stream_format = "audio";  // audio (the bytes as they are) or sse (base64 deltas)
};
nlohmann::json speech_request(const SpeechSettings& settings, const std::string& input);

// Follows a /audio/speech reply sent as server-sent events: speech.audio.delta events carry
// base64 audio, speech.audio.done ends it. `on_audio` receives each delta's decoded bytes.
// Throws std::runtime_error for an event that is not JSON, carries an error, or whose audio
// is not base64.
class SpeechStream {
 public:
  void event(const std::string& data, const std::function<void(std::string_view)>& on_audio);
  bool done() const { return done_; }

 private:
  bool done_ = false;
};

// RFC 4648 base64 (with or without padding; white space ignored). Throws std::runtime_error
// naming the first character that is not base64.
std::string base64_decode(std::string_view text);

}  // namespace vita::openai
