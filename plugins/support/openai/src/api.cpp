#include <vita_openai/api.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>

namespace vita::openai {

using nlohmann::json;

namespace {

bool valid_env_name(std::string_view n) {
  if (n.empty() || std::isdigit(static_cast<unsigned char>(n[0]))) return false;
  return std::all_of(n.begin(), n.end(), [](unsigned char c) { return std::isalnum(c) || c == '_'; });
}

std::string url_encode(std::string_view s) {
  static const char* hex = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') {
      out.push_back(static_cast<char>(c));
    } else {
      out.push_back('%');
      out.push_back(hex[c >> 4]);
      out.push_back(hex[c & 15]);
    }
  }
  return out;
}

// Bodies can be anything (an HTML error page from a proxy, binary); keep a readable start.
std::string excerpt(std::string_view s, std::size_t limit = 200) {
  std::string out;
  for (unsigned char c : s.substr(0, limit)) out.push_back(c < 0x20 ? ' ' : static_cast<char>(c));
  if (s.size() > limit) out += "...";
  return out;
}

std::string json_string(const json& j, const char* key) {
  if (!j.is_object()) return {};
  auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

}  // namespace

Endpoint::Endpoint(const EndpointSettings& s) {
  base_url_ = s.base_url;
  while (!base_url_.empty() && base_url_.back() == '/') base_url_.pop_back();
  if (base_url_.rfind("http://", 0) != 0 && base_url_.rfind("https://", 0) != 0)
    throw SettingError("base_url", "base_url \"" + s.base_url + "\" must start with http:// or https://");
  if (base_url_.find_first_of("?# ") != std::string::npos)
    throw SettingError("base_url", "base_url \"" + s.base_url +
                                       "\" must not hold a query, fragment or space (Azure's api-version goes in "
                                       "the api_version parameter)");
  if (s.auth == "bearer") auth_ = Auth::bearer;
  else if (s.auth == "api-key") auth_ = Auth::api_key;
  else if (s.auth == "none") auth_ = Auth::none;
  else throw SettingError("auth", "auth \"" + s.auth + "\" must be bearer, api-key or none");
  api_version_ = s.api_version;

  if (auth_ == Auth::none || s.api_key_env.empty()) return;
  if (!valid_env_name(s.api_key_env))
    throw SettingError("api_key_env", "api_key_env \"" + s.api_key_env +
                                          "\" is not an environment variable name (it names the variable that "
                                          "holds the key; the key itself never goes in a pipeline file)");
  const char* value = std::getenv(s.api_key_env.c_str());
  if (!value || !*value)
    throw SettingError("api_key_env", "environment variable " + s.api_key_env +
                                          " (named by api_key_env) is not set or empty: export the API key "
                                          "in it, or set api_key_env = \"\" for a server that needs no key");
  key_ = value;
  while (!key_.empty() && std::isspace(static_cast<unsigned char>(key_.back()))) key_.pop_back();
  if (key_.find_first_of("\r\n") != std::string::npos || key_.empty())
    throw SettingError("api_key_env", "environment variable " + s.api_key_env +
                                          " holds line breaks or only white space; it must hold just the key");
}

std::string Endpoint::url(std::string_view path) const {
  std::string u = base_url_ + std::string(path);
  if (!api_version_.empty()) u += "?api-version=" + url_encode(api_version_);
  return u;
}

std::vector<std::pair<std::string, std::string>> Endpoint::headers() const {
  std::vector<std::pair<std::string, std::string>> h = {{"Content-Type", "application/json"},
                                                        {"Accept", "application/json, text/event-stream"}};
  if (!key_.empty()) {
    if (auth_ == Auth::bearer) h.emplace_back("Authorization", "Bearer " + key_);
    if (auth_ == Auth::api_key) h.emplace_back("api-key", key_);
  }
  return h;
}

std::string Endpoint::redact(std::string text) const {
  if (!key_.empty()) {
    for (auto pos = text.find(key_); pos != std::string::npos; pos = text.find(key_, pos))
      text.replace(pos, key_.size(), "[redacted]");
  }
  // OpenAI's 401 echoes a masked form ("sk-abc***wxyz"), which still shows part of the key.
  for (auto pos = text.find("sk-"); pos != std::string::npos; pos = text.find("sk-", pos + 3)) {
    if (pos > 0 && (std::isalnum(static_cast<unsigned char>(text[pos - 1])))) continue;
    std::size_t end = pos + 3;
    while (end < text.size() && (std::isalnum(static_cast<unsigned char>(text[end])) || text[end] == '-' ||
                                 text[end] == '_' || text[end] == '*'))
      ++end;
    if (end - pos >= 8) text.replace(pos, end - pos, "sk-[redacted]");
  }
  return text;
}

http::Options http_options() {
  http::Options o;
  o.user_agent = "vita-openai/0.1";
  o.proxy = http::Proxy::environment;
  o.max_body = 4 * 1024 * 1024;
  return o;
}

std::string describe_failure(const http::Response& r, const Endpoint& endpoint) {
  std::string why;
  switch (r.failure) {
    case http::Failure::timeout: why = "timeout: " + r.error; break;
    case http::Failure::network: why = "network error: " + r.error; break;
    case http::Failure::aborted:
    case http::Failure::cancelled:
    case http::Failure::too_large: why = r.error; break;
    case http::Failure::none:
      if (r.status >= 200 && r.status < 300) return {};
      why = "HTTP " + std::to_string(r.status);
      try {
        const json body = json::parse(r.body);
        const json& err = body.contains("error") ? body["error"] : body;
        std::string code = json_string(err, "code");
        if (code.empty()) code = json_string(err, "type");
        if (!code.empty()) why += " (" + code + ")";
        std::string message = json_string(err, "message");
        if (message.empty() && body.contains("error") && body["error"].is_string())
          message = body["error"].get<std::string>();
        if (!message.empty()) why += ": " + excerpt(message);
      } catch (const json::exception&) {
        if (!r.body.empty()) why += ": " + excerpt(r.body);
      }
      if (r.status == 401 || r.status == 403) why += " (the server refused the credentials)";
      if (r.status == 429) why += " (rate limited or out of quota)";
      break;
  }
  return endpoint.redact(why);
}

json chat_request(const ChatSettings& s, const std::vector<ChatMessage>& messages) {
  json m = json::array();
  for (const auto& msg : messages) m.push_back({{"role", msg.role}, {"content", msg.content}});
  json body = {{"model", s.model},
               {"messages", std::move(m)},
               {"temperature", s.temperature},
               {s.max_tokens_field, s.max_tokens},
               {"presence_penalty", s.presence_penalty},
               {"stream", s.stream}};
  if (s.top_p) body["top_p"] = *s.top_p;
  if (s.seed) body["seed"] = *s.seed;
  return body;
}

// A reply body as a JSON object; an error object from the server becomes its message.
static json parse_reply_object(std::string_view text) {
  json body;
  try {
    body = json::parse(text);
  } catch (const json::exception&) {
    throw std::runtime_error("malformed reply: not JSON: " + excerpt(text, 80));
  }
  if (!body.is_object()) throw std::runtime_error("malformed reply: not a JSON object");
  if (body.contains("error"))
    throw std::runtime_error("server error: " + excerpt(json_string(body["error"], "message")));
  return body;
}

ChatReply parse_chat_reply(std::string_view text) {
  const json body = parse_reply_object(text);
  const auto choices = body.find("choices");
  if (choices == body.end() || !choices->is_array() || choices->empty())
    throw std::runtime_error("malformed reply: no choices");
  const json& choice = (*choices)[0];
  const auto message = choice.is_object() ? choice.find("message") : choice.end();
  if (!choice.is_object() || message == choice.end() || !message->is_object())
    throw std::runtime_error("malformed reply: choices[0] has no message");
  ChatReply reply;
  reply.finish_reason = json_string(choice, "finish_reason");
  const auto content = message->find("content");
  if (content == message->end() || !content->is_string()) {
    const std::string refusal = json_string(*message, "refusal");
    if (!refusal.empty()) throw std::runtime_error("the model refused: " + excerpt(refusal));
    throw std::runtime_error("malformed reply: choices[0].message.content is not a string");
  }
  reply.text = content->get<std::string>();
  return reply;
}

void ChatStream::event(const std::string& data, const std::function<void(std::string_view)>& on_text) {
  if (done_) return;
  if (data == "[DONE]") {
    done_ = true;
    return;
  }
  json chunk;
  try {
    chunk = json::parse(data);
  } catch (const json::exception&) {
    throw std::runtime_error("malformed stream: chunk is not JSON: " + excerpt(data, 80));
  }
  if (!chunk.is_object()) throw std::runtime_error("malformed stream: chunk is not a JSON object");
  if (chunk.contains("error"))
    throw std::runtime_error("server error in stream: " + excerpt(json_string(chunk["error"], "message")));
  const auto choices = chunk.find("choices");
  if (choices == chunk.end() || !choices->is_array())
    throw std::runtime_error("malformed stream: chunk has no choices");
  ++chunks_;
  if (choices->empty()) return;  // the usage chunk of stream_options.include_usage
  const json& choice = (*choices)[0];
  if (!choice.is_object()) throw std::runtime_error("malformed stream: choices[0] is not an object");
  if (const auto delta = choice.find("delta"); delta != choice.end() && delta->is_object()) {
    if (const auto content = delta->find("content"); content != delta->end() && content->is_string()) {
      const auto& piece = content->get_ref<const std::string&>();
      if (!piece.empty()) on_text(piece);
    }
  }
  if (const std::string reason = json_string(choice, "finish_reason"); !reason.empty()) finish_reason_ = reason;
}

json moderation_request(const std::string& model, const std::string& text) {
  json body = {{"input", text}};
  if (!model.empty()) body["model"] = model;
  return body;
}

std::string our_category(std::string_view c) {
  const std::string_view head = c.substr(0, c.find('/'));
  if (head == "self-harm") return "self_harm";
  if (head == "violence") return "violence";
  if (head == "sexual") return "sexual";
  if (head == "harassment" || head == "hate") return "harassment_hate";
  return {};
}

ModerationScores parse_moderation_reply(std::string_view text) {
  const json body = parse_reply_object(text);
  const auto results = body.find("results");
  if (results == body.end() || !results->is_array() || results->empty() || !(*results)[0].is_object())
    throw std::runtime_error("malformed reply: no results");
  const json& r = (*results)[0];
  const auto flagged = r.find("flagged");
  if (flagged == r.end() || !flagged->is_boolean())
    throw std::runtime_error("malformed reply: results[0].flagged missing");
  const auto scores = r.find("category_scores");
  if (scores == r.end() || !scores->is_object())
    throw std::runtime_error("malformed reply: results[0].category_scores missing");

  ModerationScores out;
  out.api_flagged = flagged->get<bool>();
  for (const auto& [key, value] : scores->items()) {
    if (!value.is_number()) continue;  // illicit* may be null with legacy models
    const std::string ours = our_category(key);
    const double v = value.get<double>();
    if (ours == "self_harm") out.self_harm = std::max(out.self_harm, v);
    if (ours == "violence") out.violence = std::max(out.violence, v);
    if (ours == "sexual") out.sexual = std::max(out.sexual, v);
    if (ours == "harassment_hate") out.harassment_hate = std::max(out.harassment_hate, v);
  }
  if (const auto cats = r.find("categories"); cats != r.end() && cats->is_object()) {
    for (const auto& [key, value] : cats->items()) {
      if (!value.is_boolean() || !value.get<bool>()) continue;
      std::string ours = our_category(key);
      if (ours.empty()) ours = "other";
      if (std::find(out.api_flagged_categories.begin(), out.api_flagged_categories.end(), ours) ==
          out.api_flagged_categories.end())
        out.api_flagged_categories.push_back(ours);
    }
  }
  return out;
}

MultipartForm multipart_form(const std::vector<FormField>& fields) {
  std::string boundary = "vita-form-boundary";
  auto occurs = [&] {
    for (const auto& f : fields)
      if (f.value.find(boundary) != std::string::npos) return true;
    return false;
  };
  for (int n = 0; occurs(); ++n)
    boundary = "vita-form-boundary-" + std::to_string(n) + "-" + std::to_string(fields.size());
  MultipartForm form;
  form.content_type = "multipart/form-data; boundary=" + boundary;
  for (const auto& f : fields) {
    form.body += "--" + boundary + "\r\nContent-Disposition: form-data; name=\"" + f.name + "\"";
    if (!f.filename.empty()) form.body += "; filename=\"" + f.filename + "\"";
    form.body += "\r\n";
    if (!f.content_type.empty()) form.body += "Content-Type: " + f.content_type + "\r\n";
    form.body += "\r\n" + f.value + "\r\n";
  }
  form.body += "--" + boundary + "--\r\n";
  return form;
}

Transcription parse_transcription_reply(std::string_view body) {
  json j;
  try {
    j = json::parse(body);
  } catch (const json::exception&) {
    throw std::runtime_error("transcription reply is not JSON: " + excerpt(std::string(body)));
  }
  if (!j.is_object() || !j.contains("text") || !j["text"].is_string())
    throw std::runtime_error("transcription reply has no text: " + excerpt(j.dump()));
  Transcription t;
  t.text = j["text"].get<std::string>();
  const auto first = t.text.find_first_not_of(" \t\r\n");
  const auto last = t.text.find_last_not_of(" \t\r\n");
  t.text = first == std::string::npos ? "" : t.text.substr(first, last - first + 1);
  if (j.contains("segments") && j["segments"].is_array()) {
    double sum = 0;
    int n = 0;
    for (const auto& seg : j["segments"]) {
      if (seg.is_object() && seg.contains("avg_logprob") && seg["avg_logprob"].is_number()) {
        sum += seg["avg_logprob"].get<double>();
        ++n;
      }
    }
    if (n > 0) t.confidence = std::clamp(std::exp(sum / n), 0.0, 1.0);
  }
  if (j.contains("words") && j["words"].is_array()) {
    for (const auto& w : j["words"]) {
      if (!w.is_object() || !w.contains("word") || !w["word"].is_string())
        throw std::runtime_error("transcription reply has a word without text: " + excerpt(w.dump()));
      TranscriptionWord word;
      word.word = w["word"].get<std::string>();
      word.start_s = w.value("start", 0.0);
      word.end_s = w.value("end", word.start_s);
      t.words.push_back(std::move(word));
    }
  }
  return t;
}

json speech_request(const SpeechSettings& s, const std::string& input) {
  json body = {{"model", s.model},
               {"input", input},
               {"voice", s.voice},
               {"response_format", s.response_format},
               {"speed", s.speed}};
  if (!s.instructions.empty()) body["instructions"] = s.instructions;
  if (s.stream_format != "audio") body["stream_format"] = s.stream_format;
  return body;
}

void SpeechStream::event(const std::string& data, const std::function<void(std::string_view)>& on_audio) {
  if (done_) return;
  json e;
  try {
    e = json::parse(data);
  } catch (const json::exception&) {
    throw std::runtime_error("malformed speech stream: event is not JSON: " + excerpt(data, 80));
  }
  if (!e.is_object()) throw std::runtime_error("malformed speech stream: event is not a JSON object");
  if (e.contains("error"))
    throw std::runtime_error("server error in speech stream: " + excerpt(json_string(e["error"], "message")));
  const std::string type = json_string(e, "type");
  if (type == "speech.audio.done") {
    done_ = true;
  } else if (type == "speech.audio.delta") {
    const auto audio = e.find("audio");
    if (audio == e.end() || !audio->is_string())
      throw std::runtime_error("malformed speech stream: a delta without audio");
    const std::string bytes = base64_decode(audio->get_ref<const std::string&>());
    if (!bytes.empty()) on_audio(bytes);
  }
  // Other event types may appear as the API grows: ignored, as clients must.
}

std::string base64_decode(std::string_view text) {
  std::string out;
  out.reserve(text.size() / 4 * 3);
  std::uint32_t bits = 0;
  int have = 0;
  bool padding = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    int v;
    if (c >= 'A' && c <= 'Z') v = c - 'A';
    else if (c >= 'a' && c <= 'z') v = c - 'a' + 26;
    else if (c >= '0' && c <= '9') v = c - '0' + 52;
    else if (c == '+') v = 62;
    else if (c == '/') v = 63;
    else if (c == '=') {
      padding = true;
      continue;
    } else if (c == ' ' || c == '\n' || c == '\r' || c == '\t') continue;
    else
      throw std::runtime_error("not base64: character " + std::to_string(static_cast<unsigned char>(c)) +
                               " at offset " + std::to_string(i));
    if (padding) throw std::runtime_error("not base64: data after '=' padding at offset " + std::to_string(i));
    bits = (bits << 6) | static_cast<std::uint32_t>(v);
    have += 6;
    if (have >= 8) {
      have -= 8;
      out += static_cast<char>((bits >> have) & 0xff);
    }
  }
  // 6 leftover bits cannot be a byte: a truncated quantum.
  if (have >= 6) throw std::runtime_error("not base64: the text ends inside a byte");
  return out;
}

}  // namespace vita::openai
