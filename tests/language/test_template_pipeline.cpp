// language.template in a real pipeline: the tree calls its `generate` service over the bus,
// as a session does, and says the reply; a recorder keeps what was said.
#include "../runtime/runtime_helpers.hpp"

#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;

TEST_CASE("a tree asks language.template for lines over the bus", "[language][runtime]") {
  vita_test::TempDir dir;
  const fs::path exercises = fs::path(VITA_SOURCE_DIR) / "configs" / "exercises";
  const auto file = dir.write("session.toml", R"([pipeline]
name = "template_session"
transport = "inproc"
plugin_paths = [")" + std::string(VITA_PLUGIN_DIR) +
                                                  R"("]
log_level = "warn"
tick_hz = 50

[[node]]
id = "language"
plugin = "language.template"
params = { exercises_dir = ")" + exercises.string() +
                                                  R"(", seed = 3 }

[[node]]
id = "record"
plugin = "utility.recorder"
params = { file = "said.jsonl" }
inputs = { in = "tree/say" }

[tree]
root = "session"

[tree.nodes.session]
type = "Sequence"
children = ["summary", "say_summary", "question", "say_question", "wrong"]

[tree.nodes.summary]
type = "CallService"
service = "language/generate"
body = { fields = { action = "summarise", exercise = "savouring", week = 1, turn = 1, coachee = "P01", coachee_text = "I went hiking with my sister.", seed = 17 } }
store = "line"

[tree.nodes.say_summary]
type = "Publish"
topic = "say"
message = "utterance"
body = { text = "{line.text}", emotion = "{line.emotion}", gesture = "{line.gesture}", meta = "{line.meta}" }

[tree.nodes.question]
type = "CallService"
service = "language/generate"
body = { fields = { action = "follow_up", exercise = "gratitude", week = 2, turn = 2, coachee = "P01", coachee_text = "My neighbour helped me carry the shopping.", history = [], seed = 17 } }
store = "line"

[tree.nodes.say_question]
type = "Publish"
topic = "say"
message = "utterance"
body = { text = "{line.text}", emotion = "{line.emotion}", gesture = "{line.gesture}", meta = "{line.meta}" }

# A request without `fields` and an unknown exercise are remote errors, which the tree sees as a failed call.
[tree.nodes.wrong]
type = "Sequence"
children = ["no_fields", "unknown"]

[tree.nodes.no_fields]
type = "Fallback"
children = [
  { type = "CallService", service = "language/generate", body = { action = "summarise", exercise = "savouring" }, store = "bad" },
  { type = "Publish", topic = "say", message = "utterance", body = { text = "{bad_error}" } },
]

[tree.nodes.unknown]
type = "Fallback"
children = [
  { type = "CallService", service = "language/generate", body = { fields = { action = "summarise", exercise = "juggling" } }, store = "bad" },
  { type = "Publish", topic = "say", message = "utterance", body = { text = "{bad_error}" } },
]
)");
  auto runtime = vita_test::make_runtime(file);
  runtime->start();
  CHECK(runtime->wait() == vita::core::RunOutcome::tree_success);

  const auto lines = vita_test::read_lines(dir / "said.jsonl");
  REQUIRE(lines.size() == 4);
  const auto summary = nlohmann::json::parse(lines[0])["body"];
  CHECK_THAT(summary["text"].get<std::string>(), Contains("you went hiking with your sister"));
  CHECK(summary["emotion"] == "happy");
  CHECK(summary["gesture"] == "nod");
  CHECK(summary["meta"]["backend"] == "template");
  CHECK(summary["meta"]["kind"] == "summarise");

  const auto question = nlohmann::json::parse(lines[1])["body"];
  CHECK_THAT(question["text"].get<std::string>(), Contains("your neighbour"));
  CHECK(question["meta"]["slot"]["type"] == "person");
  CHECK(question["emotion"] == "curious");

  const auto no_fields = nlohmann::json::parse(lines[2])["body"]["text"].get<std::string>();
  CHECK_THAT(no_fields, Contains("remote_error") && Contains("body.fields") && Contains("action"));
  const auto unknown = nlohmann::json::parse(lines[3])["body"]["text"].get<std::string>();
  CHECK_THAT(unknown, Contains("remote_error") && Contains("unknown exercise 'juggling'"));
}
