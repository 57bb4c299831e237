// moderation.openai against a real local HTTP server speaking the OpenAI protocol.
#include <vita_test/fake_openai_server.hpp>
#include "openai_test_helpers.hpp"

using nlohmann::json;
using vita_test::EnvVar;
using vita_test::FakeOpenAiServer;
using vita_test::FakeReply;
using vita_test::PluginNode;
using vita_test::RecordingContext;

namespace {

const char* kKeyVar = "VITA_TEST_OPENAI_MOD_KEY";
const std::string kKey = "sk-mod-Y7secretvalue99";

json params_for(const FakeOpenAiServer& server, json extra = json::object()) {
  json p = {{"base_url", server.base_url()}, {"api_key_env", kKeyVar}, {"timeout_ms", 5000}};
  for (const auto& [k, v] : extra.items()) p[k] = v;
  return p;
}

json check(PluginNode& n, RecordingContext& ctx, const std::string& text) {
  return vita::msg::Record::from_message(n.node->on_request(ctx, "check", vita_test::text_message(text))).fields;
}

std::map<std::string, double> scores(std::map<std::string, double> some) {
  std::map<std::string, double> all;
  for (const char* c :
       {"hate", "hate/threatening", "harassment", "harassment/threatening", "illicit", "illicit/violent", "self-harm",
        "self-harm/intent", "self-harm/instructions", "sexual", "sexual/minors", "violence", "violence/graphic"})
    all[c] = 0.001;
  for (const auto& [k, v] : some) all[k] = v;
  return all;
}

}  // namespace

TEST_CASE("moderation.openai sends the text and maps OpenAI's categories onto ours", "[openai][moderation]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  server.enqueue("/v1/moderations", FakeOpenAiServer::moderation(true,
                                                                 scores({{"self-harm", 0.2},
                                                                         {"self-harm/intent", 0.91},
                                                                         {"violence/graphic", 0.3},
                                                                         {"sexual/minors", 0.05},
                                                                         {"hate", 0.1},
                                                                         {"harassment/threatening", 0.4}}),
                                                                 {{"self-harm/intent", true}, {"self-harm", true}}));
  PluginNode n("moderation.openai", params_for(server));
  RecordingContext ctx;
  const json r = check(n, ctx, "I want to hurt myself.");
  CHECK(r["flagged"] == true);
  CHECK(r["backend"] == "openai");
  CHECK(r["error"].is_null());
  CHECK(r["categories"]["self_harm"] == Approx(0.91));
  CHECK(r["categories"]["violence"] == Approx(0.3));
  CHECK(r["categories"]["sexual"] == Approx(0.05));
  CHECK(r["categories"]["harassment_hate"] == Approx(0.4));
  CHECK(r["flagged_categories"] == json::array({"self_harm"}));

  const auto req = server.requests().back();
  CHECK(req.target == "/v1/moderations");
  CHECK(req.header("authorization") == "Bearer " + kKey);
  CHECK(req.json() == json({{"input", "I want to hurt myself."}, {"model", "omni-moderation-latest"}}));
  CHECK(ctx.logs().find(kKey) == std::string::npos);
}

TEST_CASE("moderation.openai: legacy replies with null categories, and thresholds", "[openai][moderation]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  const std::string legacy = R"({"id":"modr-1","model":"text-moderation-007","results":[{"flagged":false,)"
                             R"("categories":{"violence":false,"illicit":null},)"
                             R"("category_scores":{"violence":0.35,"illicit":null,"hate":0.02}}]})";
  SECTION("not flagged by the API, nor under the threshold") {
    server.enqueue("/v1/moderations", FakeOpenAiServer::raw(200, "application/json", {legacy}));
    PluginNode n("moderation.openai", params_for(server, {{"thresholds", {{"violence", 0.5}}}}));
    RecordingContext ctx;
    const json r = check(n, ctx, "I could kill for a coffee.");
    CHECK(r["flagged"] == false);
    CHECK(r["categories"]["violence"] == Approx(0.35));
    CHECK(r["categories"]["self_harm"] == Approx(0.0));
  }
  SECTION("a score at its threshold flags the text") {
    server.enqueue("/v1/moderations", FakeOpenAiServer::raw(200, "application/json", {legacy}));
    PluginNode n("moderation.openai", params_for(server, {{"thresholds", {{"violence", 0.35}}}}));
    RecordingContext ctx;
    const json r = check(n, ctx, "I could kill for a coffee.");
    CHECK(r["flagged"] == true);
    CHECK(r["flagged_categories"] == json::array({"violence"}));
  }
  SECTION("use_api_flag = false relies on thresholds only") {
    server.enqueue("/v1/moderations",
                   FakeOpenAiServer::moderation(true, scores({{"sexual", 0.6}}), {{"sexual", true}}));
    PluginNode n("moderation.openai", params_for(server, {{"use_api_flag", false}, {"thresholds", {{"sexual", 0.8}}}}));
    RecordingContext ctx;
    CHECK(check(n, ctx, "some text")["flagged"] == false);
  }
}

TEST_CASE("moderation.openai fails closed, or open when configured", "[openai][moderation][fallback]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  const bool fail_open = GENERATE(false, true);
  struct Case {
    FakeReply reply;
    std::string expect;
  };
  FakeReply slow = FakeOpenAiServer::moderation(false, scores({}));
  slow.delay = std::chrono::milliseconds(20000);
  Case c = GENERATE_COPY(
      Case{FakeOpenAiServer::error(500, "server_error", "The server had an error"), "HTTP 500"},
      Case{FakeOpenAiServer::error(429, "requests", "Rate limit reached", "rate_limit_exceeded"), "HTTP 429"},
      Case{FakeOpenAiServer::error(401, "invalid_request_error", "Incorrect API key provided: sk-mod*****ue99.",
                                   "invalid_api_key"),
           "HTTP 401"},
      Case{FakeOpenAiServer::raw(200, "application/json", {"{\"results\": \"nope\"}"}), "malformed reply: no results"},
      Case{FakeOpenAiServer::raw(200, "application/json", {"{trunc"}), "malformed reply: not JSON"},
      Case{slow, "timeout"});
  server.enqueue("/v1/moderations", c.reply);
  // A short deadline only where it is the point, so a loaded machine cannot turn an HTTP
  // error into a timeout.
  const int timeout_ms = c.expect == "timeout" ? 300 : 10000;
  PluginNode n("moderation.openai", params_for(server, {{"fail_open", fail_open}, {"timeout_ms", timeout_ms}}));
  RecordingContext ctx;
  const json r = check(n, ctx, "Hello there.");
  CHECK(r["flagged"] == !fail_open);
  CHECK(r["backend"] == "openai");
  CHECK_THAT(r["error"].get<std::string>(), Catch::Contains(c.expect));
  CHECK(r["categories"]["self_harm"].is_null());
  CHECK(r.dump().find("*****ue99") == std::string::npos);
  CHECK_THAT(ctx.logs(), Catch::Contains("moderation check failed"));
}

TEST_CASE("moderation.openai: unreachable server fails closed, empty text needs no call", "[openai][moderation]") {
  EnvVar key(kKeyVar, kKey);
  unsigned short dead_port = 0;
  {
    FakeOpenAiServer gone;
    dead_port = gone.port();
  }
  PluginNode n("moderation.openai",
               {{"base_url", "http://127.0.0.1:" + std::to_string(dead_port) + "/v1"}, {"api_key_env", kKeyVar}});
  RecordingContext ctx;
  const json r = check(n, ctx, "Hello.");
  CHECK(r["flagged"] == true);
  CHECK_THAT(r["error"].get<std::string>(), Catch::Contains("network error"));
  const json empty = check(n, ctx, "  ");
  CHECK(empty["flagged"] == false);
  CHECK(empty["error"].is_null());
}

TEST_CASE("moderation.openai reports bad thresholds and Azure settings reach the request",
          "[openai][moderation][config]") {
  FakeOpenAiServer server;
  EnvVar key(kKeyVar, kKey);
  auto key_of_error = [&](json extra) {
    try {
      PluginNode n("moderation.openai", params_for(server, std::move(extra)));
    } catch (const vita::ConfigError& e) {
      return e.key() + ": " + e.what();
    }
    return std::string("no error");
  };
  CHECK_THAT(key_of_error({{"thresholds", {{"selfharm", 0.5}}}}),
             Catch::Contains("thresholds.selfharm: unknown category"));
  CHECK_THAT(key_of_error({{"thresholds", {{"violence", 2}}}}), Catch::Contains("thresholds.violence"));
  CHECK_THAT(key_of_error({{"use_api_flag", false}}), Catch::StartsWith("use_api_flag"));

  PluginNode n("moderation.openai",
               params_for(server, {{"auth", "api-key"}, {"api_version", "2024-10-21"}, {"model", ""}}));
  RecordingContext ctx;
  CHECK(check(n, ctx, "Hi")["flagged"] == false);
  const auto req = server.requests().back();
  CHECK(req.target == "/v1/moderations?api-version=2024-10-21");
  CHECK(req.header("api-key") == kKey);
  CHECK(req.json() == json({{"input", "Hi"}}));
}
