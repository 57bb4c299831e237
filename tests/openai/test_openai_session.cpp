// Whole weekly sessions through every shipped language back-end and safety screen, as a lab
// runs them: the real `vita` binary, the shipped session tree and the configs/language/ and
// configs/safety/ files, answers typed on stdin, the OpenAI-protocol plugins talking to the
// protocol test server, and the session record read back.
#include <vita_test/fake_openai_server.hpp>
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>
#include "openai_test_helpers.hpp"

#include <filesystem>

using nlohmann::json;
using vita::test::kEightAnswers;
using vita::test::read_json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::turns_of;
using vita_test::FakeOpenAiServer;
using Catch::Contains;
namespace fs = std::filesystem;

namespace {

const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";

// The line the exercise file scripts for `kind`, as language.template says it: what every
// back-end must say for that kind.
std::string scripted_line(const std::string& exercise, const std::string& kind) {
  static vita_test::PluginNode offline("language.template", {{"exercises_dir", (kConfigs / "exercises").string()}});
  vita_test::RecordingContext ctx;
  const json request = {{"action", kind}, {"exercise", exercise}, {"week", 1}, {"coachee", "reference"}};
  return vita::msg::Utterance::from_message(offline.node->on_request(ctx, "generate", vita_test::record(request))).text;
}

// A session pipeline as the shipped ones are composed, with the language and safety files
// named: the adaptive policy, the console robot.
fs::path compose(const vita::test::TempDir& dir, const std::string& language, const std::string& safety) {
  auto q = [](const fs::path& p) { return "\"" + p.string() + "\""; };
  return dir.write(language + "-" + safety + ".toml",
                   "include = [" + q(kConfigs / "parts/session-nodes.toml") + ", " +
                       q(kConfigs / "parts/session-tree.toml") + ", " + q(kConfigs / "policies/adaptive.toml") + ", " +
                       q(kConfigs / "robots/console.toml") + ", " + q(kConfigs / "language" / (language + ".toml")) +
                       ", " + q(kConfigs / "safety" / (safety + ".toml")) + "]\n\n[pipeline]\nname = \"session-" +
                       language + "-" + safety + "\"\nlog_level = \"warn\"\n");
}

struct Week {
  vita::test::CommandResult run;
  json meta;                // session.json
  std::vector<json> turns;  // turns.jsonl
};

// One week of coachee `coachee` through `pipeline`, with `extra` options (already quoted).
Week run_week(const vita::test::TempDir& dir, const fs::path& pipeline, const std::string& coachee, int week,
              const std::string& extra) {
  const auto input = dir.write("answers.txt", kEightAnswers);
  const fs::path records = dir.path() / "records";
  Week w;
  w.run = run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " + shell_quote(pipeline.string()) +
                      " --coachee " + coachee + " --week " + std::to_string(week) + " --set " +
                      shell_quote("session.records=\"" + records.string() + "\"") + " --set " +
                      shell_quote("policy.coachee_models=\"" + (dir.path() / "models").string() + "\"") + " " + extra +
                      " < " + shell_quote(input.string()));
  if (!fs::is_directory(records / coachee)) return w;
  for (const auto& e : fs::directory_iterator(records / coachee)) {
    const json meta = read_json(e.path() / "session.json");
    if (meta["week"] == week) {
      w.meta = meta;
      w.turns = turns_of(e.path());
    }
  }
  return w;
}

std::size_t count_path(const FakeOpenAiServer& server, const std::string& path) {
  std::size_t n = 0;
  for (const auto& r : server.requests()) n += r.path() == path;
  return n;
}

}  // namespace

TEST_CASE("a whole session, week 1 and week 2, runs through every language back-end and safety screen",
          "[openai][session]") {
  FakeOpenAiServer server;
  const std::string llm_line = "It sounds like the walk meant a lot to you. What did you notice on the way?";
  server.set_chat_text(llm_line);
  const std::string weeks[] = {"savouring", "gratitude"};
  int coachee = 0;
  for (const std::string language : {"template", "openai"}) {
    for (const std::string safety : {"local", "openai"}) {
      DYNAMIC_SECTION(language << " language, " << safety << " safety") {
        vita::test::TempDir dir;
        // vita-llm.toml is the openai/local pair; the README's flags point it at the server.
        const fs::path pipeline = language == "openai" && safety == "local" ? kConfigs / "pipelines" / "vita-llm.toml"
                                                                            : compose(dir, language, safety);
        std::string extra;
        if (language == "openai")
          extra += "--set language.base_url=" + server.base_url() + " --set language.api_key_env=\"\" ";
        if (safety == "openai")
          extra += "--set safety.base_url=" + server.base_url() + " --set safety.api_key_env=\"\" ";
        const std::string id = "S0" + std::to_string(++coachee);
        for (int week : {1, 2}) {
          const std::size_t chats_before = count_path(server, "/v1/chat/completions");
          const std::size_t checks_before = count_path(server, "/v1/moderations");
          const Week w = run_week(dir, pipeline, id, week, extra);
          INFO("week " << week << "\n" << w.run.out);
          REQUIRE(w.run.status == 0);
          REQUIRE(w.meta.is_object());
          CHECK(w.meta["exercise"] == weeks[week - 1]);
          CHECK(w.meta["end_reason"] == "completed");
          // Every scripted line of the week was said, the closing last.
          const std::string closing = scripted_line(weeks[week - 1], "closing");
          CHECK_THAT(w.run.out, Contains("coach: " + scripted_line(weeks[week - 1], "explanation")) &&
                                    Contains("coach: " + scripted_line(weeks[week - 1], "first_question")) &&
                                    Contains("coach: " + closing));
          const bool introduced =
              w.run.out.find("coach: " + scripted_line(weeks[week - 1], "introduction")) != std::string::npos;
          CHECK(introduced == (week == 1));
          const auto last_coach_line = w.run.out.rfind("coach: ");
          CHECK(w.run.out.compare(last_coach_line, 7 + closing.size(), "coach: " + closing) == 0);

          REQUIRE(w.turns.size() == 8);
          for (std::size_t i = 0; i + 1 < w.turns.size(); ++i) {
            INFO("turn " << i);
            const json& line = w.turns[i]["line"];
            CHECK(line["meta"]["backend"] == language);
            CHECK(w.turns[i]["moderation"]["coachee"]["flagged"] == false);
            CHECK(w.turns[i]["moderation"]["line"]["flagged"] == false);
            CHECK(w.turns[i]["moderation"]["line"]["backend"] == safety);
            if (language == "openai" && line["meta"].value("scripted", false) == false) {
              CHECK(line["meta"]["fallback"] == false);
              CHECK(line["text"] == llm_line);
            }
          }
          const std::size_t chats = count_path(server, "/v1/chat/completions") - chats_before;
          const std::size_t checks = count_path(server, "/v1/moderations") - checks_before;
          // The model writes the decided lines only; the scripted ones never reach it.
          CHECK(chats == (language == "openai" ? 7u : 0u));
          // Each of the 8 answers and each of the 7 decided lines is screened.
          CHECK(checks == (safety == "openai" ? 15u : 0u));
        }
      }
    }
  }
}

TEST_CASE("a session with the LLM coach completes on the template's lines when the API is down or failing",
          "[openai][session][fallback]") {
  vita::test::TempDir dir;
  const fs::path pipeline = kConfigs / "pipelines" / "vita-llm.toml";
  std::string base_url;
  std::unique_ptr<FakeOpenAiServer> failing;
  SECTION("nothing listens at base_url") {
    auto closed = std::make_unique<FakeOpenAiServer>();
    base_url = closed->base_url();
    closed.reset();  // its port is free again: connections are refused
  }
  SECTION("the server answers every request with HTTP 500") {
    failing = std::make_unique<FakeOpenAiServer>();
    failing->on("/v1/chat/completions", [](const vita_test::RecordedRequest&) {
      return FakeOpenAiServer::error(500, "server_error", "The server had an error");
    });
    base_url = failing->base_url();
  }
  const Week w =
      run_week(dir, pipeline, "F01", 1, "--set language.base_url=" + base_url + " --set language.api_key_env=\"\"");
  INFO(w.run.out);
  REQUIRE(w.run.status == 0);
  REQUIRE(w.meta.is_object());
  CHECK(w.meta["end_reason"] == "completed");
  CHECK_THAT(w.run.out, Contains("coach: " + scripted_line("savouring", "closing")));
  REQUIRE(w.turns.size() == 8);
  for (std::size_t i = 0; i + 1 < w.turns.size(); ++i) {
    INFO("turn " << i);
    const json& meta = w.turns[i]["line"]["meta"];
    if (meta.value("scripted", false)) continue;  // a forced repair needs no model
    CHECK(meta["fallback"] == true);
    CHECK(meta["fallback_backend"] == "template");
    CHECK_FALSE(w.turns[i]["line"]["text"].get<std::string>().empty());
  }
  if (failing) CHECK(failing->requests().size() == 7);
}
