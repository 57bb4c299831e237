// language.openai and moderation.openai in a real pipeline: the tree asks for a line, checks
// it and says it, while a recorder keeps the sentences streamed on the way.
#include <vita_test/fake_openai_server.hpp>
#include "openai_test_helpers.hpp"

#include "../runtime/runtime_helpers.hpp"

using nlohmann::json;
using vita_test::EnvVar;
using vita_test::FakeOpenAiServer;

TEST_CASE("a pipeline generates a line over the OpenAI protocol, moderates it and says it", "[openai][pipeline]") {
  FakeOpenAiServer server;
  server.set_chat_text("Your friend sounds lovely. What did you talk about?");
  EnvVar key("VITA_TEST_OPENAI_PIPE_KEY", std::string("sk-pipe-0123456789abcdef"));
  vita_test::TempDir dir;
  const auto record = dir / "record.jsonl";
  const std::string head = "[pipeline]\nname = \"openai\"\ntransport = \"inproc\"\ntick_hz = 50\nplugin_paths = [\"" +
                           std::string(VITA_PLUGIN_DIR) + "\"]\nlog_level = \"warn\"\n";
  const auto file = dir.write("p.toml", head + R"(
[[node]]
id = "llm"
plugin = "language.openai"
[node.params]
base_url = ")" + server.base_url() + R"("
api_key_env = "VITA_TEST_OPENAI_PIPE_KEY"
exercises_dir = ")" + vita_test::openai_fixture("exercises") +
                                            R"("
timeout_ms = 4000

[[node]]
id = "safety"
plugin = "moderation.openai"
[node.params]
base_url = ")" + server.base_url() + R"("
api_key_env = "VITA_TEST_OPENAI_PIPE_KEY"

[[node]]
id = "record"
plugin = "utility.recorder"
params = { file = ")" + record.string() + R"(" }
inputs = { in = [{ from = "llm/sentences", queue = 64 }, "tree/say"] }

[tree]
root = "turn"
[tree.nodes.turn]
type = "Sequence"
children = ["write", "check", "say"]

[tree.nodes.write]
type = "CallService"
service = "llm/generate"
deadline_ms = 6000
body = { fields = { action = "follow_up", exercise = "gratitude", week = 2, turn = 1, coachee_text = "I met an old friend.", history = [] } }
store = "reply"

[tree.nodes.check]
type = "CallService"
service = "safety/check"
message = "text"
deadline_ms = 6000
body = { text = "{reply.text}" }
store = "verdict"

[tree.nodes.say]
type = "Publish"
topic = "say"
message = "utterance"
body = { text = "{reply.text}", meta = { flagged = "{verdict.fields.flagged}" } }
)");
  auto runtime = vita_test::make_runtime(file);
  runtime->start();
  const auto outcome = runtime->wait();
  INFO("stop reason: " << runtime->stop_reason());
  CHECK(outcome == vita::core::RunOutcome::tree_success);

  std::vector<std::string> sentences;
  std::string said;
  for (const auto& line : vita_test::read_lines(record)) {
    const json j = json::parse(line);
    if (j["source"] == "llm/sentences") sentences.push_back(j["body"]["text"]);
    if (j["source"] == "tree/say") said = j["body"]["text"];
  }
  CHECK(sentences == std::vector<std::string>{"Your friend sounds lovely.", "What did you talk about?"});
  CHECK(said == "Your friend sounds lovely. What did you talk about?");

  const auto requests = server.requests();
  REQUIRE(requests.size() == 2);
  CHECK(requests[0].path() == "/v1/chat/completions");
  CHECK(requests[0].json()["stream"] == true);
  CHECK(requests[1].path() == "/v1/moderations");
  CHECK(requests[1].json()["input"] == said);
}

TEST_CASE("a pipeline falls back to language.template's line when the API fails", "[openai][pipeline][fallback]") {
  FakeOpenAiServer server;
  server.enqueue("/v1/chat/completions", FakeOpenAiServer::error(500, "server_error", "The server had an error"));
  vita_test::TempDir dir;
  const auto record = dir / "record.jsonl";
  const std::string exercises = std::string(VITA_SOURCE_DIR) + "/configs/exercises";
  const std::string head =
      "[pipeline]\nname = \"openai_fallback\"\ntransport = \"inproc\"\ntick_hz = 50\nplugin_paths = [\"" +
      std::string(VITA_PLUGIN_DIR) + "\"]\nlog_level = \"warn\"\n";
  const auto file = dir.write("p.toml", head + R"(
[[node]]
id = "llm"
plugin = "language.openai"
calls = { fallback = "template/generate" }
[node.params]
base_url = ")" + server.base_url() + R"("
api_key_env = ""
exercises_dir = ")" + exercises + R"("

[[node]]
id = "template"
plugin = "language.template"
params = { exercises_dir = ")" + exercises + R"(" }

[[node]]
id = "record"
plugin = "utility.recorder"
params = { file = ")" + record.string() + R"(" }
inputs = { in = [{ from = "llm/sentences", queue = 64 }, "tree/say"] }

[tree]
root = "turn"
[tree.nodes.turn]
type = "Sequence"
children = ["write", "say"]

[tree.nodes.write]
type = "CallService"
service = "llm/generate"
deadline_ms = 6000
body = { fields = { action = "summarise", exercise = "gratitude", week = 2, turn = 1, seed = 3, coachee_text = "My neighbour helped me carry the shopping up the stairs.", history = [] } }
store = "reply"

[tree.nodes.say]
type = "Publish"
topic = "say"
message = "utterance"
body = { text = "{reply.text}", meta = { fallback = "{reply.meta.fallback}", from = "{reply.meta.fallback_backend}", error = "{reply.meta.error}" } }
)");
  auto runtime = vita_test::make_runtime(file);
  runtime->start();
  const auto outcome = runtime->wait();
  INFO("stop reason: " << runtime->stop_reason());
  CHECK(outcome == vita::core::RunOutcome::tree_success);

  json said;
  std::vector<std::string> sentences;
  for (const auto& line : vita_test::read_lines(record)) {
    const json j = json::parse(line);
    if (j["source"] == "tree/say") said = j["body"];
    if (j["source"] == "llm/sentences") sentences.push_back(j["body"]["text"]);
  }
  INFO(said.dump());
  REQUIRE(said.is_object());
  CHECK_FALSE(said["text"].get<std::string>().empty());
  CHECK(said["meta"]["from"] == "template");
  CHECK_THAT(said["meta"]["error"].get<std::string>(), Catch::Contains("HTTP 500"));
  CHECK_FALSE(sentences.empty());
  CHECK(server.requests().size() == 1);
}
