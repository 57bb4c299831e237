// language.openai: the coach's summarise, follow-up and new-episode lines from an
// OpenAI-compatible chat completions API (OpenAI, Azure OpenAI, Ollama, llama.cpp's server,
// vLLM). The prompt is the paper's: the exercise description as system context, the whole
// dialogue, then the action's request as the last user message. The exercise's scripted
// lines (introduction, explanation, first question, closing, repair) are said from the
// exercise files as written, the same as language.template says them. Replies are streamed
// and cut into sentences as they arrive, so a speaker downstream can start at the first
// sentence. Whatever goes wrong (deadline, HTTP status, network, malformed reply) the caller
// still gets a line: the fallback back-end's or a scripted one, marked as such.
#include <vita/vita.hpp>
#include <vita_exercise/answer.hpp>
#include <vita_exercise/exercise.hpp>
#include <vita_openai/api.hpp>
#include <vita_openai/endpoint_params.hpp>
#include <vita_openai/sentences.hpp>
#include <vita_openai/sse.hpp>

#include <spdlog/spdlog.h>

#include <chrono>
#include <map>
#include <memory>
#include <optional>

namespace {

using nlohmann::json;
namespace oa = vita::openai;
namespace exf = vita::exercise;

// The requests appended to the dialogue, word for word from the paper.
const std::map<std::string, std::string, std::less<>> kPrompts = {
    {"summarise", "Can you please summarise what the Human has just shared?"},
    {"follow_up", "Can you please ask me a follow-up question about the exercise episode I have just shared?"},
    {"new_episode", "Can you please ask me about a new episode to share?"},
};

struct Request {
  std::string action;
  std::string exercise;
  long long week = 0;
  long long turn = 0;
  std::optional<long long> seed;
  std::string coachee_text;
  std::string name;           // the coachee's name for {name}, when the study keeps one
  std::string next_exercise;  // the exercise id {next_exercise} names, when not the next in order
  std::vector<std::pair<std::string, std::string>> history;  // (coach|coachee, text)
};

std::string field_string(const json& f, const char* key, bool required) {
  auto it = f.find(key);
  if (it == f.end() || it->is_null()) {
    if (required) throw std::runtime_error(std::string("generate: request field '") + key + "' is missing");
    return {};
  }
  if (!it->is_string()) throw std::runtime_error(std::string("generate: request field '") + key + "' must be a string");
  return it->get<std::string>();
}

long long field_int(const json& f, const char* key) {
  auto it = f.find(key);
  if (it == f.end() || it->is_null()) return 0;
  if (!it->is_number_integer())
    throw std::runtime_error(std::string("generate: request field '") + key + "' must be an integer");
  return it->get<long long>();
}

Request parse_request(const vita::Message& m) {
  const json f = vita::msg::Record::from_message(m).fields;
  if (!f.is_object()) throw std::runtime_error("generate: the request's fields must be an object");
  Request r;
  r.action = field_string(f, "action", true);
  r.exercise = field_string(f, "exercise", true);
  r.week = field_int(f, "week");
  r.turn = field_int(f, "turn");
  if (auto it = f.find("seed"); it != f.end() && !it->is_null()) r.seed = field_int(f, "seed");
  r.coachee_text = field_string(f, "coachee_text", false);
  r.name = field_string(f, "name", false);
  r.next_exercise = field_string(f, "next_exercise", false);
  if (auto it = f.find("history"); it != f.end() && !it->is_null()) {
    if (!it->is_array()) throw std::runtime_error("generate: request field 'history' must be an array");
    for (std::size_t i = 0; i < it->size(); ++i) {
      const json& h = (*it)[i];
      const std::string where = "generate: history[" + std::to_string(i) + "]";
      if (!h.is_object() || !h.contains("role") || !h["role"].is_string() || !h.contains("text") ||
          !h["text"].is_string())
        throw std::runtime_error(where + " must be {role, text} with string values");
      const std::string role = h["role"].get<std::string>();
      if (role != "coach" && role != "coachee")
        throw std::runtime_error(where + ".role \"" + role + "\" must be coach or coachee");
      r.history.emplace_back(role, h["text"].get<std::string>());
    }
  }
  return r;
}

std::string join(const std::vector<std::string>& parts) {
  std::string out;
  for (const auto& p : parts) {
    if (!out.empty()) out.push_back(' ');
    out += p;
  }
  return out;
}

class OpenAiLanguage final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("language.openai", vita::Kind::language,
                     "Coach lines from an OpenAI-compatible chat API (OpenAI, Azure, Ollama, llama.cpp, vLLM), "
                     "streamed by sentence, with a marked fallback line on any failure; the exercise's scripted "
                     "lines from its file");
    c.offer("generate", "record", "utterance",
            "A line of any kind the session asks for: summarise, follow_up, new_episode from the model; repair, "
            "introduction, explanation, first_question, closing from the exercise file "
            "(docs/session-protocol.md); meta: backend, kind, latency_ms, scripted, fallback, error")
        .accepting("fields.action", exf::generated_kinds());
    c.output("sentences", "utterance",
             "Each sentence of each reply as soon as it is complete (meta: final=false, index, request, kind, turn)");
    c.call("fallback", "record", "utterance",
           "Another language back-end (e.g. language.template) asked for the line when the API fails", false);
    vita::openai::declare_endpoint_params(c, "http://127.0.0.1:11434/v1");
    c.param("model", vita::ParamType::string, "Model (Azure: ignored, the deployment in base_url decides)")
        .def("gpt-3.5-turbo");
    c.param("temperature", vita::ParamType::number, "Sampling temperature").def(0.9).range(0, 2);
    c.param("max_tokens", vita::ParamType::integer, "Longest reply, in tokens").def(150).range(1, 1000000);
    c.param("max_tokens_field", vita::ParamType::string,
            "Request field for max_tokens: max_tokens, or max_completion_tokens for newer OpenAI models")
        .def("max_tokens")
        .one_of({"max_tokens", "max_completion_tokens"});
    c.param("presence_penalty", vita::ParamType::number, "Penalty for repeating topics").def(0.6).range(-2, 2);
    c.param("top_p", vita::ParamType::number, "Nucleus sampling; sent only when below 1").def(1.0).range(0, 1);
    c.param("send_seed", vita::ParamType::boolean, "Pass the request's seed to the server (where supported)")
        .def(false);
    c.param("timeout_ms", vita::ParamType::integer,
            "Deadline for the whole reply; keep it below the caller's deadline so the fallback arrives in time")
        .def(8000)
        .range(50, 600000);
    c.param("stream", vita::ParamType::boolean, "Stream the reply (server-sent events) and publish sentences early")
        .def(true);
    c.param("exercises_dir", vita::ParamType::path, "Directory of <id>.toml exercise files");
    c.param("new_episode", vita::ParamType::string,
            "Who writes new_episode lines: llm (the paper's prompt) or scripted (the exercise's new_episode lines)")
        .def("llm")
        .one_of({"llm", "scripted"});
    c.param("max_history", vita::ParamType::integer, "Most recent history entries sent; 0 sends the whole dialogue")
        .def(0)
        .at_least(0);
    c.param("max_answer_bytes", vita::ParamType::integer,
            "Longest answer (and history entry) put in the prompt: a pasted text is cut there, with a warning, "
            "so that it costs neither its length in tokens nor a refused request; 0 sends all of it")
        .def(static_cast<std::int64_t>(exf::kMaxAnswerBytes))
        .at_least(0);
    c.param("fallback_timeout_ms", vita::ParamType::integer, "Deadline of the fallback service call")
        .def(1000)
        .range(10, 60000);
    c.param("fallback_summarise", vita::ParamType::string, "Fallback line for summarise without a fallback service")
        .def("Thank you for sharing that with me.");
    c.param("fallback_follow_up", vita::ParamType::string, "Fallback line for follow_up without a fallback service")
        .def("Can you tell me a little more about that?");
    return c;
  }

  void configure(const vita::Params& p) override {
    endpoint_ = oa::endpoint_from(p);
    settings_.model = p.get<std::string>("model");
    if (settings_.model.empty()) throw vita::ConfigError("model", "model must not be empty");
    settings_.temperature = p.get<double>("temperature");
    settings_.max_tokens = p.get<int>("max_tokens");
    settings_.max_tokens_field = p.get<std::string>("max_tokens_field");
    settings_.presence_penalty = p.get<double>("presence_penalty");
    if (const double top_p = p.get<double>("top_p"); top_p < 1.0) settings_.top_p = top_p;
    settings_.stream = p.get<bool>("stream");
    send_seed_ = p.get<bool>("send_seed");
    timeout_ = std::chrono::milliseconds(p.get<long long>("timeout_ms"));
    fallback_timeout_ = std::chrono::milliseconds(p.get<long long>("fallback_timeout_ms"));
    scripted_new_episode_ = p.get<std::string>("new_episode") == "scripted";
    max_history_ = p.get<std::size_t>("max_history");
    max_answer_bytes_ = p.get<std::size_t>("max_answer_bytes");
    fallback_summarise_ = p.get<std::string>("fallback_summarise");
    fallback_follow_up_ = p.get<std::string>("fallback_follow_up");
    const std::string dir = p.get<std::string>("exercises_dir");
    if (dir.empty())
      throw vita::ConfigError("exercises_dir", "exercises_dir must name the directory of exercise files");
    try {
      exercises_ = exf::load_exercises(dir);
    } catch (const std::exception& e) {
      throw vita::ConfigError("exercises_dir", e.what());
    }
    exercises_dir_ = dir;
    http_ = std::make_unique<vita::http::Client>(oa::http_options());
  }

  void start(vita::Context& ctx) override {
    ctx.log().info("{} at {} ({}, {} exercise(s), {})", settings_.model, endpoint_->base_url(),
                   settings_.stream ? "streaming" : "not streaming", exercises_.size(),
                   endpoint_->has_key() ? "with API key" : "without API key");
  }

  vita::Message on_request(vita::Context& ctx, std::string_view service, const vita::Message& request) override {
    if (service != "generate") throw std::runtime_error("language.openai offers only 'generate'");
    const auto t0 = std::chrono::steady_clock::now();
    Request r = parse_request(request);
    bound_answers(ctx, r);
    const exf::Exercise& ex = exercise(r.exercise);
    ++request_count_;
    sentence_index_ = 0;

    vita::msg::Utterance u;
    // `request` matches the reply to the sentences published for it (utility.speech_stream).
    u.meta = {{"backend", "openai"}, {"kind", r.action}, {"request", request_count_}};
    if (exf::is_scripted_kind(r.action)) {
      u.text = fill(ex.scripted(r.action), r, ex);
      u.meta["scripted"] = true;
      publish_all(ctx, u.text, r);
    } else if (r.action == "repair" || (r.action == "new_episode" && scripted_new_episode_)) {
      u.text = scripted(r.action == "repair" ? ex.repair : ex.new_episode, r, ex, "");
      u.meta["scripted"] = true;
      publish_all(ctx, u.text, r);
    } else if (!kPrompts.count(r.action)) {
      std::string kinds;
      for (const auto& k : exf::generated_kinds()) kinds += (kinds.empty() ? "" : ", ") + k;
      throw std::runtime_error("generate: unknown action \"" + r.action + "\" (expected one of " + kinds + ")");
    } else {
      generate(ctx, r, ex, request, u);
    }
    express(u, ex, r.action);
    u.meta["latency_ms"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return u.to_message();
  }

 private:
  const exf::Exercise& exercise(const std::string& id) const {
    auto it = exercises_.find(id);
    if (it != exercises_.end()) return it->second;
    std::string known;
    for (const auto& [k, v] : exercises_) known += (known.empty() ? "" : ", ") + k;
    throw std::runtime_error("generate: no exercise \"" + id + "\" in " + exercises_dir_ + " (has: " + known + ")");
  }

  // Varies the scripted lines: by the session's seed and turn when given (reproducible runs),
  // otherwise in rotation.
  std::string scripted(const std::vector<std::string>& lines, const Request& r, const exf::Exercise& ex,
                       const std::string& otherwise) {
    if (lines.empty()) return otherwise;
    std::size_t i = 0;
    if (r.seed)
      i = static_cast<std::size_t>(
          (static_cast<unsigned long long>(*r.seed) + static_cast<unsigned long long>(r.turn)) % lines.size());
    else i = rotation_++ % lines.size();
    return fill(lines[i], r, ex);
  }

  std::string fill(const std::string& line, const Request& r, const exf::Exercise& ex) const {
    return exf::fill_placeholders(line, r.name, exf::next_exercise_name(exercises_, ex.id, r.next_exercise));
  }

  // The answer and every history entry cut to max_answer_bytes; the same cut of the same text
  // keeps the latest answer recognisable in the history (messages() says it once).
  void bound_answers(vita::Context& ctx, Request& r) const {
    std::size_t cut = 0;
    auto bound = [&](std::string& text) {
      const std::size_t length = text.size();
      text.resize(exf::answer_prefix(text, max_answer_bytes_));
      if (text.size() == length) return;
      if (cut++ == 0)
        ctx.log().warn("{}", exf::answer_cut_warning(r.action + " for turn " + std::to_string(r.turn), text.size(),
                                                     length, "max_answer_bytes"));
    };
    bound(r.coachee_text);
    for (auto& entry : r.history) bound(entry.second);
    if (cut > 1)
      ctx.log().warn("{} for turn {}: {} texts of the prompt cut to max_answer_bytes", r.action, r.turn, cut);
  }

  std::vector<oa::ChatMessage> messages(const Request& r, const exf::Exercise& ex) const {
    std::vector<oa::ChatMessage> m;
    m.push_back({"system", exf::fill_placeholders(ex.description, r.name, "")});
    std::size_t first = 0;
    if (max_history_ > 0 && r.history.size() > max_history_) first = r.history.size() - max_history_;
    for (std::size_t i = first; i < r.history.size(); ++i) {
      const auto& [role, text] = r.history[i];
      if (text.empty()) continue;
      m.push_back({role == "coach" ? "assistant" : "user", text});
    }
    // The protocol sends the latest answer both ways; it is said once either way.
    const bool already =
        !r.history.empty() && r.history.back().first == "coachee" && r.history.back().second == r.coachee_text;
    if (!r.coachee_text.empty() && !already) m.push_back({"user", r.coachee_text});
    m.push_back({"user", kPrompts.at(r.action)});
    return m;
  }

  void publish_sentence(vita::Context& ctx, const std::string& s, const Request& r) {
    vita::msg::Utterance part;
    part.text = s;
    part.meta = {{"final", false}, {"index", sentence_index_++}, {"request", request_count_}, {"kind", r.action},
                 {"turn", r.turn}, {"backend", "openai"}};
    ctx.publish("sentences", part.to_message());
  }

  void publish_all(vita::Context& ctx, const std::string& text, const Request& r) {
    for (const auto& s : oa::split_sentences(text)) publish_sentence(ctx, s, r);
  }

  void generate(vita::Context& ctx, const Request& r, const exf::Exercise& ex, const vita::Message& request,
                vita::msg::Utterance& u) {
    oa::ChatSettings s = settings_;
    if (send_seed_ && r.seed) s.seed = *r.seed;
    vita::http::Request http;
    http.url = endpoint_->url("/chat/completions");
    http.headers = endpoint_->headers();
    http.body = oa::chat_request(s, messages(r, ex)).dump();
    http.timeout = timeout_;

    oa::SentenceSplitter splitter;
    oa::SseParser sse;
    oa::ChatStream stream;
    std::vector<std::string> published;
    std::string stream_error;
    auto on_text = [&](std::string_view piece) {
      for (auto& sentence : splitter.push(piece)) {
        publish_sentence(ctx, sentence, r);
        published.push_back(std::move(sentence));
      }
    };
    auto on_event = [&](const std::string& data) { stream.event(data, on_text); };
    vita::http::DataHandler on_data;
    if (s.stream) {
      on_data = [&](std::string_view bytes) {
        try {
          // Reading on after [DONE] lets curl see the end of the body and keep the
          // connection for the next turn.
          sse.feed(bytes, on_event);
          return true;
        } catch (const std::exception& e) {
          stream_error = e.what();
          return false;
        }
      };
    }
    const vita::http::Response resp = http_->send(http, on_data);
    const bool event_stream = resp.content_type.rfind("text/event-stream", 0) == 0;

    std::string error;
    std::string finish_reason;
    // A connection dropped after [DONE] lost nothing: the reply is complete.
    const bool complete_anyway = resp.failure == vita::http::Failure::network && resp.status >= 200 &&
                                 resp.status < 300 && event_stream && stream.done();
    if (!stream_error.empty()) error = endpoint_->redact(stream_error);
    else if (!complete_anyway) error = oa::describe_failure(resp, *endpoint_);  // "" for a usable reply
    if (error.empty() && s.stream && event_stream) {
      try {
        sse.finish(on_event);
        if (!stream.finished()) error = "stream ended before the reply was complete (no finish_reason or [DONE])";
      } catch (const std::exception& e) {
        error = endpoint_->redact(e.what());
      }
      finish_reason = stream.finish_reason();
      u.meta["streamed"] = true;
    } else if (error.empty()) {
      // Not streamed, or a server that ignored stream=true and answered in one piece.
      try {
        const oa::ChatReply reply = oa::parse_chat_reply(resp.body);
        on_text(reply.text);
        finish_reason = reply.finish_reason;
      } catch (const std::exception& e) {
        error = endpoint_->redact(e.what());
      }
      u.meta["streamed"] = false;
    }
    if (error.empty()) {
      if (std::string rest = splitter.finish(); !rest.empty()) {
        publish_sentence(ctx, rest, r);
        published.push_back(std::move(rest));
      }
      if (published.empty()) error = "the reply was empty";
    }

    if (error.empty()) {
      u.text = join(published);
      u.meta["fallback"] = false;
      u.meta["model"] = settings_.model;
      u.meta["sentences"] = published.size();
      if (!finish_reason.empty()) u.meta["finish_reason"] = finish_reason;
      ctx.log().info("{} for {} turn {}: {} sentence(s){}", r.action, r.exercise, r.turn, published.size(),
                     finish_reason == "length" ? " (cut at max_tokens)" : "");
      return;
    }
    if (!published.empty()) {
      // Sentences already went out, and a speaker may be saying them: the reply keeps them
      // instead of starting over with a different line.
      ctx.log().warn("{} for {} turn {}: reply broke off after {} sentence(s): {}", r.action, r.exercise, r.turn,
                     published.size(), error);
      u.text = join(published);
      u.meta["fallback"] = false;
      u.meta["truncated"] = true;
      u.meta["error"] = error;
      u.meta["model"] = settings_.model;
      u.meta["sentences"] = published.size();
      return;
    }
    fallback(ctx, r, ex, request, error, u);
  }

  void fallback(vita::Context& ctx, const Request& r, const exf::Exercise& ex, const vita::Message& request,
                const std::string& error, vita::msg::Utterance& u) {
    u.meta["fallback"] = true;
    u.meta["error"] = error;
    const vita::CallResult other = ctx.call_sync("fallback", request, fallback_timeout_);
    if (other.ok()) {
      try {
        const auto line = vita::msg::Utterance::from_message(other.reply);
        if (!line.text.empty()) {
          ctx.log().warn("{} for {} turn {}: using the fallback service's line: {}", r.action, r.exercise, r.turn,
                         error);
          u.text = line.text;
          u.emotion = line.emotion;
          u.gesture = line.gesture;
          if (line.meta.is_object() && line.meta.contains("backend")) u.meta["fallback_backend"] = line.meta["backend"];
          publish_all(ctx, u.text, r);
          return;
        }
      } catch (const std::exception&) {
        // a malformed fallback reply: the scripted line below is still fine
      }
    } else if (other.status != vita::CallResult::Status::not_connected) {
      ctx.log().warn("fallback service failed too ({}): {}", vita::to_string(other.status), other.error);
    }
    ctx.log().warn("{} for {} turn {}: using the scripted fallback line: {}", r.action, r.exercise, r.turn, error);
    if (r.action == "summarise") u.text = fallback_summarise_;
    else if (r.action == "follow_up") u.text = fallback_follow_up_;
    else u.text = scripted(ex.new_episode, r, ex, fallback_follow_up_);
    u.meta["fallback_backend"] = "scripted";
    publish_all(ctx, u.text, r);
  }

  void express(vita::msg::Utterance& u, const exf::Exercise& ex, const std::string& kind) const {
    if (!u.emotion.empty() || !u.gesture.empty()) return;
    auto it = ex.expression.find(kind);
    if (it == ex.expression.end()) return;
    u.emotion = it->second.emotion;
    u.gesture = it->second.gesture;
  }

  std::unique_ptr<oa::Endpoint> endpoint_;
  std::unique_ptr<vita::http::Client> http_;
  oa::ChatSettings settings_;
  bool send_seed_ = false;
  bool scripted_new_episode_ = false;
  std::size_t max_history_ = 0;
  std::size_t max_answer_bytes_ = exf::kMaxAnswerBytes;
  std::chrono::milliseconds timeout_{8000};
  std::chrono::milliseconds fallback_timeout_{1000};
  std::string fallback_summarise_, fallback_follow_up_;
  exf::Exercises exercises_;
  std::string exercises_dir_;
  std::size_t rotation_ = 0;
  long long request_count_ = 0;
  long long sentence_index_ = 0;
};

}  // namespace

VITA_PLUGIN(OpenAiLanguage)
