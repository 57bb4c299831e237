// language.openai against a real local HTTP server speaking the OpenAI protocol.
#include <vita_test/fake_openai_server.hpp>
#include "openai_test_helpers.hpp"

#include <vita_test/temp_dir.hpp>

#include <fstream>
#include <sstream>

using nlohmann::json;
using vita_test::EnvVar;
using vita_test::FakeOpenAiServer;
using vita_test::FakeReply;
using vita_test::PluginNode;
using vita_test::RecordingContext;

namespace {

const char* kKeyVar = "VITA_TEST_OPENAI_KEY";
const std::string kKey = "sk-test-Zq81secretKEYvalue42";

json params_for(const FakeOpenAiServer& server, json extra = json::object()) {
  json p = {{"base_url", server.base_url()},
            {"api_key_env", kKeyVar},
            {"exercises_dir", vita_test::openai_fixture("exercises")},
            {"timeout_ms", 10000}};
  for (const auto& [k, v] : extra.items()) p[k] = v;
  return p;
}

json generate_request(const std::string& action) {
  return {{"action", action},
          {"exercise", "gratitude"},
          {"week", 2},
          {"turn", 3},
          {"coachee_text", "My neighbour helped me carry the shopping."},
          {"history",
           {{{"role", "coach"}, {"text", "What are you grateful for this week?"}},
            {{"role", "coachee"}, {"text", "My sister called me."}},
            {{"role", "coach"}, {"text", "How lovely. Anything else?"}}}},
          {"seed", 17}};
}

vita::msg::Utterance generate(PluginNode& n, RecordingContext& ctx, const json& request) {
  return vita::msg::Utterance::from_message(n.node->on_request(ctx, "generate", vita_test::record(request)));
}

std::vector<std::string> texts(const std::vector<vita::msg::Utterance>& us) {
  std::vector<std::string> out;
  for (const auto& u : us) out.push_back(u.text);
  return out;
}

}  // namespace

TEST_CASE("language.openai sends the paper's settings, the key and the dialogue in order", "[openai][language]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  const bool stream = GENERATE(true, false);
  PluginNode n("language.openai", params_for(server, {{"stream", stream}}));
  RecordingContext ctx;

  const std::map<std::string, std::string> prompts = {
      {"summarise", "Can you please summarise what the Human has just shared?"},
      {"follow_up", "Can you please ask me a follow-up question about the exercise episode I have just shared?"},
      {"new_episode", "Can you please ask me about a new episode to share?"}};
  for (const auto& [action, prompt] : prompts) {
    const auto u = generate(n, ctx, generate_request(action));
    CHECK(u.text == "That sounds like a lovely moment. What made it special for you?");
    CHECK(u.meta["backend"] == "openai");
    CHECK(u.meta["fallback"] == false);
    CHECK(u.meta["kind"] == action);
    CHECK(u.meta["streamed"] == stream);
    CHECK(u.meta.contains("latency_ms"));

    const auto req = server.requests().back();
    CHECK(req.method == "POST");
    CHECK(req.target == "/v1/chat/completions");
    CHECK(req.header("authorization") == "Bearer " + kKey);
    CHECK(req.header("content-type") == "application/json");
    const json body = req.json();
    CHECK(body["model"] == "gpt-3.5-turbo");
    CHECK(body["temperature"] == Approx(0.9));
    CHECK(body["max_tokens"] == 150);
    CHECK(body["presence_penalty"] == Approx(0.6));
    CHECK(body["stream"] == stream);
    CHECK_FALSE(body.contains("top_p"));
    CHECK_FALSE(body.contains("seed"));
    const json expected = json::array({
        {{"role", "system"}, {"content", "FIXTURE SYSTEM CONTEXT: you coach the gratitude exercise."}},
        {{"role", "assistant"}, {"content", "What are you grateful for this week?"}},
        {{"role", "user"}, {"content", "My sister called me."}},
        {{"role", "assistant"}, {"content", "How lovely. Anything else?"}},
        {{"role", "user"}, {"content", "My neighbour helped me carry the shopping."}},
        {{"role", "user"}, {"content", prompt}},
    });
    CHECK(body["messages"] == expected);
  }
  CHECK(server.requests().size() == 3);
  // The expression comes from the exercise's [expression.<kind>].
  const auto u = generate(n, ctx, generate_request("follow_up"));
  CHECK(u.emotion == "curious");
  CHECK(u.gesture == "lean_forward");
  CHECK(ctx.logs().find(kKey) == std::string::npos);
}

TEST_CASE("language.openai says the coachee's latest answer once and honours the optional settings",
          "[openai][language]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  PluginNode n("language.openai", params_for(server, {{"model", "llama3.1:8b"},
                                                      {"temperature", 0.2},
                                                      {"max_tokens", 64},
                                                      {"max_tokens_field", "max_completion_tokens"},
                                                      {"presence_penalty", 0.0},
                                                      {"top_p", 0.5},
                                                      {"send_seed", true},
                                                      {"max_history", 1}}));
  RecordingContext ctx;
  json request = generate_request("summarise");
  request["history"].push_back({{"role", "coachee"}, {"text", request["coachee_text"]}});
  generate(n, ctx, request);
  const json body = server.requests().back().json();
  CHECK(body["model"] == "llama3.1:8b");
  CHECK(body["temperature"] == Approx(0.2));
  CHECK(body["max_completion_tokens"] == 64);
  CHECK_FALSE(body.contains("max_tokens"));
  CHECK(body["top_p"] == Approx(0.5));
  CHECK(body["seed"] == 17);
  // max_history = 1 keeps only the last entry, which already is the latest answer.
  REQUIRE(body["messages"].size() == 3);
  CHECK(body["messages"][0]["role"] == "system");
  CHECK(body["messages"][1] == json({{"role", "user"}, {"content", "My neighbour helped me carry the shopping."}}));
  CHECK(body["messages"][2]["content"] == "Can you please summarise what the Human has just shared?");
}

TEST_CASE("language.openai puts at most max_answer_bytes of a pasted answer in the prompt, with a warning",
          "[openai][language][long]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  PluginNode n("language.openai", params_for(server));
  RecordingContext ctx;
  std::string pasted, earlier;
  while (pasted.size() < 1024 * 1024) pasted += "We walked along the old harbour and then had tea. ";
  while (earlier.size() < 300 * 1024) earlier += "My sister called me on Sunday. ";
  json request = generate_request("summarise");
  request["coachee_text"] = pasted;
  request["history"][1]["text"] = earlier;
  request["history"].push_back({{"role", "coachee"}, {"text", pasted}});
  generate(n, ctx, request);
  REQUIRE_FALSE(server.requests().empty());
  const json body = server.requests().back().json();
  // The system context, three history entries, the answer once (it ends the history), the prompt.
  REQUIRE(body["messages"].size() == 6);
  const auto& m = body["messages"];
  CHECK(m[1]["content"] == "What are you grateful for this week?");
  for (std::size_t i : {2, 4}) {
    const std::string sent = m[i]["content"];
    const std::string& whole = i == 2 ? earlier : pasted;
    CHECK(sent.size() <= 16 * 1024);
    CHECK(sent.size() > 15 * 1024);
    CHECK(whole.compare(0, sent.size(), sent) == 0);
    CHECK(whole[sent.size()] == ' ');
  }
  CHECK(m[5]["content"] == "Can you please summarise what the Human has just shared?");
  const std::string logs = ctx.logs();
  CHECK_THAT(logs, Catch::Contains(std::to_string(pasted.size())) && Catch::Contains("max_answer_bytes") &&
                       Catch::Contains("3 texts of the prompt"));

  // 0 sends the answer whole.
  FakeOpenAiServer open_server;
  PluginNode whole("language.openai", params_for(open_server, {{"max_answer_bytes", 0}}));
  RecordingContext quiet;
  json small = generate_request("summarise");
  small["coachee_text"] = earlier;
  generate(whole, quiet, small);
  CHECK(open_server.requests().back().json()["messages"][4]["content"] == earlier);
  CHECK(quiet.logs().find("max_answer_bytes") == std::string::npos);
}

TEST_CASE("language.openai assembles a stream cut at arbitrary bytes and publishes each sentence in order",
          "[openai][language][stream]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  // Deltas that split words and sentences; the SSE bytes are then re-cut into 7-byte pieces
  // (CRLF line ends included) so events and lines straddle reads.
  FakeReply proper = FakeOpenAiServer::chat_stream({"It sounds", " like your neigh", "bour was kind. Dr. Lee",
                                                    " would agree! How did it ", "feel", "?", " Tell me."});
  std::string all;
  for (const auto& p : proper.pieces) all += p;
  std::string crlf;
  for (char c : all) {
    if (c == '\n') crlf += "\r\n";
    else crlf.push_back(c);
  }
  crlf = ": keep-alive comment\r\n\r\n" + crlf;
  std::vector<std::string> pieces;
  for (std::size_t i = 0; i < crlf.size(); i += 7) pieces.push_back(crlf.substr(i, 7));
  server.enqueue("/v1/chat/completions", FakeOpenAiServer::raw(200, "text/event-stream", pieces));

  PluginNode n("language.openai", params_for(server));
  RecordingContext ctx;
  const auto u = generate(n, ctx, generate_request("follow_up"));
  const std::vector<std::string> expected = {"It sounds like your neighbour was kind.", "Dr. Lee would agree!",
                                             "How did it feel?", "Tell me."};
  CHECK(texts(ctx.on<vita::msg::Utterance>("sentences")) == expected);
  CHECK(u.text == "It sounds like your neighbour was kind. Dr. Lee would agree! How did it feel? Tell me.");
  CHECK(u.meta["fallback"] == false);
  CHECK(u.meta["streamed"] == true);
  CHECK(u.meta["sentences"] == 4);
  CHECK(u.meta["finish_reason"] == "stop");
  const auto sentences = ctx.on<vita::msg::Utterance>("sentences");
  for (std::size_t i = 0; i < sentences.size(); ++i) {
    CHECK(sentences[i].meta["index"] == i);
    CHECK(sentences[i].meta["final"] == false);
    CHECK(sentences[i].meta["kind"] == "follow_up");
    CHECK(sentences[i].meta["turn"] == 3);
    CHECK(sentences[i].meta["request"] == 1);
  }
}

TEST_CASE("language.openai publishes the first sentence while the rest of the reply is still coming",
          "[openai][language][stream]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  FakeReply reply = FakeOpenAiServer::chat_stream({"That was kind of her. ", "What did you ", "do next?"});
  // pieces: role chunk, 3 deltas, finish chunk, [DONE]. Hold before the second delta: the
  // first sentence is complete by then (its trailing space arrived), the reply is not.
  reply.hold_at = 2;
  server.enqueue("/v1/chat/completions", reply);
  PluginNode n("language.openai", params_for(server));
  RecordingContext ctx;
  std::vector<std::string> seen_before_release;
  ctx.on_publish = [&](const std::string& port, const vita::Message& m) {
    if (port != "sentences") return;
    seen_before_release.push_back(vita::msg::Utterance::from_message(m).text);
    server.release();  // only a sentence published mid-stream lets the server finish
  };
  const auto u = generate(n, ctx, generate_request("follow_up"));
  CHECK(u.meta["fallback"] == false);
  CHECK(u.text == "That was kind of her. What did you do next?");
  REQUIRE_FALSE(seen_before_release.empty());
  CHECK(seen_before_release.front() == "That was kind of her.");
}

TEST_CASE("language.openai reads a whole JSON reply when not streaming, or when the server ignores stream",
          "[openai][language]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  const bool stream = GENERATE(false, true);
  server.enqueue("/v1/chat/completions", FakeOpenAiServer::chat_json("One sentence. And another one?"));
  PluginNode n("language.openai", params_for(server, {{"stream", stream}}));
  RecordingContext ctx;
  const auto u = generate(n, ctx, generate_request("summarise"));
  CHECK(u.text == "One sentence. And another one?");
  CHECK(u.meta["fallback"] == false);
  CHECK(u.meta["streamed"] == false);
  CHECK(texts(ctx.on<vita::msg::Utterance>("sentences")) ==
        std::vector<std::string>{"One sentence.", "And another one?"});
  CHECK(server.requests().back().json()["stream"] == stream);
}

TEST_CASE("language.openai falls back to a scripted line when the reply misses the deadline",
          "[openai][language][fallback]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  FakeReply slow = FakeOpenAiServer::chat_json("Too late.");
  slow.delay = std::chrono::milliseconds(20000);
  server.enqueue("/v1/chat/completions", slow);
  PluginNode n("language.openai", params_for(server, {{"timeout_ms", 200}}));
  RecordingContext ctx;
  const auto u = generate(n, ctx, generate_request("follow_up"));
  CHECK(u.text == "Can you tell me a little more about that?");
  CHECK(u.meta["backend"] == "openai");
  CHECK(u.meta["fallback"] == true);
  CHECK(u.meta["fallback_backend"] == "scripted");
  CHECK_THAT(u.meta["error"].get<std::string>(), Catch::Contains("timeout"));
  CHECK(u.emotion == "curious");  // the fallback line keeps the kind's expression
  CHECK_THAT(ctx.logs(), Catch::Contains("scripted fallback line") && Catch::Contains("timeout"));
  CHECK(texts(ctx.on<vita::msg::Utterance>("sentences")) ==
        std::vector<std::string>{"Can you tell me a little more about that?"});
  // The fallback service was asked first; nothing was wired.
  CHECK(ctx.called_services() == std::vector<std::string>{"fallback"});
}

TEST_CASE("language.openai falls back on HTTP errors, naming the status and never the key",
          "[openai][language][fallback]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  struct Case {
    FakeReply reply;
    std::string expect;
  };
  Case c = GENERATE(
      Case{FakeOpenAiServer::error(500, "server_error", "The server had an error"), "HTTP 500"},
      Case{FakeOpenAiServer::error(429, "requests", "Rate limit reached for gpt-3.5-turbo", "rate_limit_exceeded"),
           "HTTP 429 (rate_limit_exceeded): Rate limit reached"},
      Case{FakeOpenAiServer::raw(502, "text/html", {"<html>Bad gateway</html>"}), "HTTP 502: <html>"});
  server.enqueue("/v1/chat/completions", c.reply);
  PluginNode n("language.openai", params_for(server));
  RecordingContext ctx;
  const auto u = generate(n, ctx, generate_request("summarise"));
  CHECK(u.text == "Thank you for sharing that with me.");
  CHECK(u.meta["fallback"] == true);
  CHECK_THAT(u.meta["error"].get<std::string>(), Catch::Contains(c.expect));
}

TEST_CASE("language.openai keeps the key out of errors and logs when the server refuses it",
          "[openai][language][fallback]") {
  FakeOpenAiServer server;
  server.require_key("sk-the-right-key-0000");
  EnvVar key(kKeyVar, kKey);
  PluginNode n("language.openai", params_for(server));
  RecordingContext ctx;
  const auto u = generate(n, ctx, generate_request("follow_up"));
  CHECK(u.meta["fallback"] == true);
  const std::string error = u.meta["error"].get<std::string>();
  CHECK_THAT(error, Catch::Contains("HTTP 401 (invalid_api_key)"));
  // The server echoed "sk-*****ue42": neither the key nor that masked form may come back.
  const std::string masked = kKey.substr(0, 3) + "*****" + kKey.substr(kKey.size() - 4);
  CHECK_THAT(server.requests().back().header("authorization"), Catch::Contains(kKey));
  const std::string logs = ctx.logs();
  for (const std::string& secret : {kKey, masked}) {
    CHECK(error.find(secret) == std::string::npos);
    CHECK(logs.find(secret) == std::string::npos);
    CHECK(u.meta.dump().find(secret) == std::string::npos);
  }
  CHECK_THAT(logs, Catch::Contains("HTTP 401"));
}

TEST_CASE("language.openai falls back on malformed replies", "[openai][language][fallback]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  struct Case {
    bool stream;
    FakeReply reply;
    std::string expect;
  };
  Case c = GENERATE(
      Case{true, FakeOpenAiServer::raw(200, "text/event-stream", {"data: {\"choices\": [ {\"delta\"\n\n"}),
           "malformed stream: chunk is not JSON"},
      Case{true, FakeOpenAiServer::raw(200, "text/event-stream", {"data: {\"object\":\"x\"}\n\n"}),
           "chunk has no choices"},
      Case{true,
           FakeOpenAiServer::raw(200, "text/event-stream",
                                 {"data: {\"error\":{\"message\":\"overloaded\",\"type\":\"server_error\"}}\n\n"}),
           "server error in stream: overloaded"},
      Case{true, FakeOpenAiServer::raw(200, "text/event-stream", {"data: [DONE]\n\n"}), "the reply was empty"},
      Case{false, FakeOpenAiServer::raw(200, "application/json", {"{\"choices\": []}"}), "malformed reply: no choices"},
      Case{false, FakeOpenAiServer::raw(200, "application/json", {"not json at all"}), "malformed reply: not JSON"},
      Case{false,
           FakeOpenAiServer::raw(200, "application/json",
                                 {"{\"choices\":[{\"index\":0,\"message\":{\"role\":\"assistant\",\"content\":null,"
                                  "\"refusal\":\"I cannot help\"}}]}"}),
           "the model refused: I cannot help"});
  server.enqueue("/v1/chat/completions", c.reply);
  PluginNode n("language.openai", params_for(server, {{"stream", c.stream}}));
  RecordingContext ctx;
  const auto u = generate(n, ctx, generate_request("new_episode"));
  CHECK(u.meta["fallback"] == true);
  CHECK_THAT(u.meta["error"].get<std::string>(), Catch::Contains(c.expect));
  // new_episode falls back to one of the exercise's scripted prompts, chosen by seed and turn.
  CHECK(u.text == "Scripted new episode one?");
}

TEST_CASE("language.openai: a stream that breaks off keeps the sentences already published",
          "[openai][language][stream]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  FakeReply whole = FakeOpenAiServer::chat_stream({"First sentence here. ", "Second sent"});
  SECTION("after a complete sentence: the reply is what was already said") {
    whole.pieces.resize(3);  // role chunk and both deltas: no finish, no [DONE]
    whole.cut = true;
    server.enqueue("/v1/chat/completions", whole);
    PluginNode n("language.openai", params_for(server));
    RecordingContext ctx;
    const auto u = generate(n, ctx, generate_request("follow_up"));
    CHECK(u.text == "First sentence here.");
    CHECK(u.meta["fallback"] == false);
    CHECK(u.meta["truncated"] == true);
    CHECK(u.meta["error"].is_string());
    CHECK(texts(ctx.on<vita::msg::Utterance>("sentences")) == std::vector<std::string>{"First sentence here."});
  }
  SECTION("before any sentence: the fallback line") {
    whole.pieces.resize(1);
    whole.pieces.push_back(FakeOpenAiServer::sse_event(
        {{"choices", {{{"index", 0}, {"delta", {{"content", "Half a sen"}}}, {"finish_reason", nullptr}}}}}));
    whole.cut = true;
    server.enqueue("/v1/chat/completions", whole);
    PluginNode n("language.openai", params_for(server));
    RecordingContext ctx;
    const auto u = generate(n, ctx, generate_request("follow_up"));
    CHECK(u.meta["fallback"] == true);
    CHECK(u.text == "Can you tell me a little more about that?");
    CHECK(texts(ctx.on<vita::msg::Utterance>("sentences")) ==
          std::vector<std::string>{"Can you tell me a little more about that?"});
  }
}

TEST_CASE("language.openai: a connection dropped right after [DONE] loses nothing", "[openai][language][stream]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  FakeReply reply = FakeOpenAiServer::chat_stream({"All there. ", "Every word."});
  reply.cut = true;  // no terminating chunk after data: [DONE]
  server.enqueue("/v1/chat/completions", reply);
  PluginNode n("language.openai", params_for(server));
  RecordingContext ctx;
  const auto u = generate(n, ctx, generate_request("follow_up"));
  CHECK(u.meta["fallback"] == false);
  CHECK_FALSE(u.meta.contains("truncated"));
  CHECK(u.text == "All there. Every word.");
}

TEST_CASE("language.openai fills {name} in scripted lines from the request", "[openai][language]") {
  vita::test::TempDir dir;
  std::ifstream in(vita_test::openai_fixture("exercises/gratitude.toml"));
  std::stringstream text;
  text << in.rdbuf();
  std::string toml = text.str();
  const std::string from = "repair = [\"Scripted repair one.\", \"Scripted repair two.\"]";
  REQUIRE(toml.find(from) != std::string::npos);
  toml.replace(toml.find(from), from.size(), "repair = [\"Sorry, {name}, my mistake.\"]");
  dir.write("gratitude.toml", toml);
  FakeOpenAiServer server;
  PluginNode n("language.openai", params_for(server, {{"api_key_env", ""}, {"exercises_dir", dir.path().string()}}));
  RecordingContext ctx;
  json request = generate_request("repair");
  request["name"] = "Sam";
  CHECK(generate(n, ctx, request).text == "Sorry, Sam, my mistake.");
  request.erase("name");
  CHECK(generate(n, ctx, request).text == "Sorry, my mistake.");
}

TEST_CASE("language.openai uses the wired fallback service's line when the API fails", "[openai][language][fallback]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  server.enqueue("/v1/chat/completions", FakeOpenAiServer::error(500, "server_error", "boom"));
  PluginNode n("language.openai", params_for(server));
  RecordingContext ctx;
  json asked;
  ctx.answer = [&](std::string_view service, const vita::Message& m) {
    asked = vita::msg::Record::from_message(m).fields;
    vita::msg::Utterance t;
    t.text = "It sounds like your neighbour made your day easier.";
    t.emotion = "happy";
    t.meta = {{"backend", "template"}};
    vita::CallResult r;
    r.reply = t.to_message();
    CHECK(service == "fallback");
    return r;
  };
  const auto u = generate(n, ctx, generate_request("summarise"));
  CHECK(asked == generate_request("summarise"));  // the same request goes on
  CHECK(u.text == "It sounds like your neighbour made your day easier.");
  CHECK(u.emotion == "happy");
  CHECK(u.meta["backend"] == "openai");
  CHECK(u.meta["fallback"] == true);
  CHECK(u.meta["fallback_backend"] == "template");
  CHECK_THAT(u.meta["error"].get<std::string>(), Catch::Contains("HTTP 500"));
}

TEST_CASE("language.openai: repair, and new_episode when scripted, never call the API", "[openai][language]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  PluginNode n("language.openai", params_for(server, {{"new_episode", "scripted"}}));
  RecordingContext ctx;
  json request = generate_request("repair");
  const auto repair = generate(n, ctx, request);
  CHECK(repair.text == "Scripted repair one.");  // (seed 17 + turn 3) % 2 lines
  CHECK(repair.meta["scripted"] == true);
  CHECK(repair.emotion == "sad");
  request["turn"] = 4;
  CHECK(generate(n, ctx, request).text == "Scripted repair two.");
  request["action"] = "new_episode";
  CHECK(generate(n, ctx, request).text == "Scripted new episode two?");
  // Without a seed the lines rotate.
  request.erase("seed");
  const auto a = generate(n, ctx, request).text;
  const auto b = generate(n, ctx, request).text;
  CHECK(a != b);
  CHECK(server.requests().empty());
}

TEST_CASE("language.openai speaks Azure's dialect: api-key header and api-version query", "[openai][language]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  PluginNode n("language.openai", params_for(server, {{"auth", "api-key"}, {"api_version", "2024-02-01"}}));
  RecordingContext ctx;
  CHECK(generate(n, ctx, generate_request("follow_up")).meta["fallback"] == false);
  const auto req = server.requests().back();
  CHECK(req.target == "/v1/chat/completions?api-version=2024-02-01");
  CHECK(req.header("api-key") == kKey);
  CHECK(req.header("authorization").empty());
}

TEST_CASE("language.openai talks to keyless local servers (Ollama, llama.cpp) with api_key_env empty",
          "[openai][language]") {
  FakeOpenAiServer server;
  PluginNode n("language.openai", params_for(server, {{"api_key_env", ""}}));
  RecordingContext ctx;
  CHECK(generate(n, ctx, generate_request("follow_up")).meta["fallback"] == false);
  CHECK(server.requests().back().header("authorization").empty());
}

TEST_CASE("language.openai reports bad configuration and bad requests clearly", "[openai][language][config]") {
  FakeOpenAiServer server;
  auto configure_error = [&](json extra) -> std::pair<std::string, std::string> {
    try {
      PluginNode n("language.openai", params_for(server, std::move(extra)));
    } catch (const vita::ConfigError& e) {
      return {e.key(), e.what()};
    }
    return {"", "no error"};
  };
  {
    EnvVar unset(kKeyVar, std::nullopt);
    auto [k, what] = configure_error({});
    CHECK(k == "api_key_env");
    CHECK_THAT(what, Catch::Contains(std::string("environment variable ") + kKeyVar) && Catch::Contains("not set"));
  }
  EnvVar key(kKeyVar, kKey);
  CHECK(configure_error({{"api_key_env", "sk-abc123"}}).first == "api_key_env");
  CHECK(configure_error({{"base_url", "api.openai.com/v1"}}).first == "base_url");
  CHECK(configure_error({{"base_url", "https://x.openai.azure.com/openai?api-version=1"}}).first == "base_url");
  {
    auto [k, what] = configure_error({{"exercises_dir", vita_test::openai_fixture("bad_exercises")}});
    CHECK(k == "exercises_dir");
    CHECK_THAT(what, Catch::Contains("bad_exercises/gratitude.toml") && Catch::Contains("description"));
  }
  CHECK(configure_error({{"exercises_dir", vita_test::openai_fixture("missing")}}).first == "exercises_dir");

  PluginNode n("language.openai", params_for(server));
  RecordingContext ctx;
  json bad = generate_request("follow_up");
  bad["exercise"] = "juggling";
  CHECK_THROWS_WITH(generate(n, ctx, bad), Catch::Contains("no exercise \"juggling\"") && Catch::Contains("gratitude"));
  bad = generate_request("dance");
  CHECK_THROWS_WITH(generate(n, ctx, bad), Catch::Contains("unknown action \"dance\""));
  bad = generate_request("follow_up");
  bad["history"][0]["role"] = "robot";
  CHECK_THROWS_WITH(generate(n, ctx, bad), Catch::Contains("history[0].role \"robot\""));
  CHECK(server.requests().empty());
}

TEST_CASE("language.openai reads the shipped exercise files", "[openai][language]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  PluginNode n("language.openai",
               params_for(server, {{"exercises_dir", std::string(VITA_SOURCE_DIR) + "/configs/exercises"}}));
  RecordingContext ctx;
  for (const char* id : {"savouring", "gratitude", "accomplishment", "optimism"}) {
    json request = generate_request("summarise");
    request["exercise"] = id;
    CHECK(generate(n, ctx, request).meta["fallback"] == false);
    const json system = server.requests().back().json()["messages"][0];
    CHECK(system["role"] == "system");
    CHECK(system["content"].get<std::string>().size() > 50);
    request["action"] = "repair";
    CHECK_FALSE(generate(n, ctx, request).text.empty());
  }
}

TEST_CASE("language.openai says the exercise's scripted lines as language.template does, without the API",
          "[openai][language][scripted]") {
  // The session tree asks the language back-end for the introduction, explanation, first
  // question and closing by name; an LLM coach must say them from the same exercise files.
  FakeOpenAiServer server;
  const std::string exercises = std::string(VITA_SOURCE_DIR) + "/configs/exercises";
  PluginNode llm("language.openai", params_for(server, {{"api_key_env", ""}, {"exercises_dir", exercises}}));
  PluginNode offline("language.template", {{"exercises_dir", exercises}});
  for (const char* id : {"savouring", "gratitude", "accomplishment", "optimism"}) {
    for (const char* kind : {"introduction", "explanation", "first_question", "closing"}) {
      INFO(id << " " << kind);
      RecordingContext ctx, other;
      const json request = {{"action", kind}, {"exercise", id},   {"week", 1},
                            {"turn", 0},      {"coachee", "P01"}, {"history", json::array()}};
      const auto u = generate(llm, ctx, request);
      const auto expected = generate(offline, other, request);
      CHECK_FALSE(u.text.empty());
      CHECK(u.text == expected.text);
      CHECK(u.emotion == expected.emotion);
      CHECK(u.gesture == expected.gesture);
      CHECK(u.meta["kind"] == kind);
      CHECK(u.meta["scripted"] == true);
      CHECK(u.meta["backend"] == "openai");
      // Said sentence by sentence too, so a streaming speaker needs no special case.
      std::string joined;
      for (const auto& s : texts(ctx.on<vita::msg::Utterance>("sentences"))) joined += (joined.empty() ? "" : " ") + s;
      CHECK(joined == u.text);
    }
  }
  CHECK(server.requests().empty());
}

TEST_CASE("language.openai fills {name} and {next_exercise} in scripted lines", "[openai][language][scripted]") {
  vita::test::TempDir dir;
  const std::string shipped = std::string(VITA_SOURCE_DIR) + "/configs/exercises/";
  auto read = [](const std::string& file) {
    std::ifstream in(file);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
  };
  std::string gratitude = read(shipped + "gratitude.toml");
  const auto at = gratitude.find("closing = \"\"\"");
  REQUIRE(at != std::string::npos);
  const auto end = gratitude.find("\"\"\"", at + 13);
  gratitude.replace(at, end + 3 - at, "closing = \"Goodbye, {name}. Next week: {next_exercise}.\"");
  dir.write("gratitude.toml", gratitude);
  dir.write("accomplishment.toml", read(shipped + "accomplishment.toml"));
  FakeOpenAiServer server;
  PluginNode n("language.openai", params_for(server, {{"api_key_env", ""}, {"exercises_dir", dir.path().string()}}));
  RecordingContext ctx;
  json request = {{"action", "closing"}, {"exercise", "gratitude"}, {"week", 2}, {"name", "Sam"}};
  CHECK(generate(n, ctx, request).text == "Goodbye, Sam. Next week: Accomplishment.");
  request.erase("name");
  request["next_exercise"] = "gratitude";
  CHECK(generate(n, ctx, request).text == "Goodbye. Next week: Gratitude.");
  CHECK(server.requests().empty());
}
