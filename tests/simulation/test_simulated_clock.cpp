// A simulated session measures simulated time only: how long the host takes (here a robot
// that is slow to say its first line, as a busy machine or a slow fsync makes any step) must
// not change a single state, reward or baseline in the records.
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/simulated_session.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>

using vita::test::read_json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using vita::test::replace_all;
using vita::test::toml_path;
using vita::test::write_session_with_robot;
using vita::test::measured;
using vita::test::turns_of;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";

// The pre-training study's session with test.slow_robot in place of the console robot.
// `valence_queue` replaces the session's valence queue (4096 in the shipped file) when given.
fs::path write_study(const TempDir& dir, const std::string& valence_queue = "") {
  write_session_with_robot(dir, "test.slow_robot", "slow", [&](std::string& robot) {
    if (valence_queue.empty()) return;
    const std::string shipped = "valence = { from = \"coachee/valence\", queue = 4096 }";
    REQUIRE(robot.find(shipped) != std::string::npos);
    replace_all(robot, shipped, "valence = { from = \"coachee/valence\", queue = " + valence_queue + " }");
  });
  // The storyteller has ruptures, whose stamps fall anywhere in a 10 s window.
  return dir.write("study.toml",
                   "[study]\nname = \"slow robot\"\n"
                   "weeks = [\"savouring\", \"gratitude\", \"accomplishment\", \"optimism\"]\n"
                   "turns = 12\nrupture_threshold = 3\nbaseline_s = 60\n\n"
                   "[study.policies]\nrandom = " +
                       toml_path(kConfigs / "policies" / "random.toml") +
                       "\n\n"
                       "[study.simulation]\nsession = \"session.toml\"\npersonas = " +
                       toml_path(kConfigs / "simulation" / "personas.toml") +
                       "\ncoachee_personas = [\"population\", \"storyteller\"]\n");
}

struct Session {
  std::vector<json> turns;
  json baseline;
};

vita::test::CommandResult run_simulate(const fs::path& study, const fs::path& out, int delay_ms) {
  // test.slow_robot is a test plugin: found through VITA_PLUGIN_PATH.
  return run_command("env VITA_PLUGIN_PATH=" + shell_quote(VITA_TEST_PLUGIN_DIR) + " " + shell_quote(VITA_EXE) +
                     " simulate --study " + shell_quote(study.string()) +
                     " --policy random --coachees 2 --weeks 1 --seed 2 --quiet --out " + shell_quote(out.string()) +
                     " --set robot.first_line_delay_ms=" + std::to_string(delay_ms));
}

std::map<std::string, Session> simulate(const TempDir& dir, const fs::path& study, const std::string& name,
                                        int delay_ms) {
  const fs::path out = dir / name;
  const auto r = run_simulate(study, out, delay_ms);
  INFO(r.out);
  REQUIRE(r.status == 0);
  const json summary = read_json(out / "summary.json");
  CHECK(summary.value("warnings", json::array()).empty());
  std::map<std::string, Session> sessions;
  for (const auto& s : summary["sessions"]) {
    const fs::path record = s["record_dir"].get<std::string>();
    Session& session = sessions[s["coachee"].get<std::string>()];
    for (const auto& t : turns_of(record)) session.turns.push_back(measured(t));
    session.baseline = read_json(record / "session.json")["valence_baseline"];
  }
  REQUIRE(sessions.size() == 2);
  return sessions;
}

}  // namespace

TEST_CASE("a robot slow to start speaking changes nothing in a simulated session's records", "[simulation][clock]") {
  TempDir dir;
  const fs::path study = write_study(dir);
  // 600 ms is more than the half period (250 ms) the coachee's valence samples keep from the
  // end of the 60 s baseline: a clock that counted it would move a sample out of the baseline.
  const auto instant = simulate(dir, study, "instant", 0);
  const auto slow = simulate(dir, study, "slow", 600);
  for (const auto& [coachee, a] : instant) {
    INFO("coachee " << coachee);
    const Session& b = slow.at(coachee);
    CHECK(a.baseline == b.baseline);
    REQUIRE(a.turns.size() == b.turns.size());
    for (std::size_t i = 0; i < a.turns.size(); ++i) {
      INFO("turn " << i);
      CHECK(a.turns[i] == b.turns[i]);
    }
  }
}

TEST_CASE("a queue that drops messages in a simulated session is a warning, with the count", "[simulation][clock]") {
  // A valence queue of one message cannot hold the samples of an answer, which the coachee
  // publishes at once: the session sees only some of them, so the record is not what the
  // persona drew, and the summary must say so.
  TempDir dir;
  const fs::path out = dir / "tiny-queue";
  const auto r = run_simulate(write_study(dir, "1"), out, 0);
  INFO(r.out);
  REQUIRE(r.status == 0);  // the sessions completed; their data are suspect
  CHECK_THAT(r.out, Catch::Contains("warning") && Catch::Contains("session.valence"));
  const json summary = read_json(out / "summary.json");
  REQUIRE(summary["warnings"].is_array());
  CHECK(summary["warnings"].size() >= 1);
  for (const auto& s : summary["sessions"]) {
    INFO(s.dump());
    CHECK(s["dropped_messages"].value("session.valence", 0) > 0);
  }
}
