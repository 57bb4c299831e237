// policy.dqn in a real pipeline run by `vita run`: the tree calls `decide` as a session
// does (the first request without a reward, as TOML has no null), and the coachee's model
// file is written by the node.
#include <vita_dqn/agent.hpp>
#include <vita_dqn/model_file.hpp>

#include <catch2/catch.hpp>
#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <fstream>

namespace fs = std::filesystem;
using nlohmann::json;
using vita::test::TempDir;

TEST_CASE("a pipeline's tree calls policy.dqn decide, the coachee's model is saved", "[policy][pipeline]") {
  TempDir dir;
  vita::dqn::Agent generic({}, {11, 8, 3}, 21);
  vita::dqn::save_model(dir / "generic.json", generic, {});
  fs::create_directories(dir / "coachees");
  const std::string state = "[0, 1, 0, 0, 0.4, 12.5, 0, 0, 0, 1, 0]";
  const auto pipeline = dir.write("session.toml", R"([pipeline]
name = "policy_session"
plugin_paths = [")" + std::string(VITA_PLUGIN_DIR) + R"("]
log_level = "warn"

[[node]]
id = "policy"
plugin = "policy.dqn"
[node.params]
mode = "adaptive"
model = "generic.json"
coachee_models = "coachees"
epsilon = 0.0

[[node]]
id = "record"
plugin = "utility.recorder"
params = { file = "decisions.jsonl" }
inputs = { in = "tree/decision" }

[tree]
root = "session"

[tree.nodes.session]
type = "Sequence"
children = [
  { type = "CallService", service = "policy/decide", store = "d1", body = { fields = { coachee = "P11", week = 1, turn = 1, state = )" +
                                                      state + R"( } } },
  { type = "CallService", service = "policy/decide", store = "d2", body = { fields = { coachee = "P11", week = 1, turn = 2, state = )" +
                                                      state + R"(, reward = 4.5, forced = "repair" } } },
  { type = "CallService", service = "policy/decide", store = "d3", body = { fields = { coachee = "P11", week = 1, turn = 3, state = )" +
                                                      state + R"(, reward = -2.0 } } },
  { type = "CallService", service = "policy/decide", store = "d4", body = { fields = { coachee = "P11", week = 1, turn = 4, state = )" +
                                                      state + R"(, reward = 1.0, end = true } } },
  { type = "Publish", topic = "decision", message = "record", body = { fields = { first = "{d1.action}", first_reason = "{d1.reason}", second = "{d2.action}", second_reason = "{d2.reason}" } } },
]
)");
  const auto r = vita::test::run_command(std::string(VITA_EXE) + " run " + vita::test::shell_quote(pipeline.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);

  std::ifstream rec(dir / "decisions.jsonl");
  std::string line;
  REQUIRE(std::getline(rec, line));
  const json body = json::parse(line)["body"]["fields"];
  Eigen::VectorXd s(11);
  s << 0, 1, 0, 0, 0.4, 12.5, 0, 0, 0, 1, 0;
  CHECK(body["first"] == vita::dqn::dialogue_action_names()[static_cast<std::size_t>(generic.greedy(s))]);
  CHECK(body["first_reason"] == "greedy");
  CHECK(body["second"] == "repair");
  CHECK(body["second_reason"] == "forced");

  const auto saved = vita::dqn::load_model(dir / "coachees" / "P11.json", {}, true, 0);
  // d1 -> d2 stored; d2 was a forced repair, so d2 -> d3 is not; d3 -> d4 is the terminal one.
  REQUIRE(saved.agent.replay().size() == 2);
  CHECK(saved.agent.replay().at(0).reward == 4.5);
  CHECK(saved.agent.replay().at(1).reward == 1.0);
  CHECK(saved.agent.replay().at(1).done);
  CHECK(saved.agent.decisions() == 2);  // d1 and d3; the forced one and the end are not counted
  CHECK(saved.agent.online().params() != generic.online().params());
  CHECK(saved.metadata["coachee"] == "P11");
}
