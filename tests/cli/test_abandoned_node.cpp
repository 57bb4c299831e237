// A node that misses the stop deadline (test.stubborn and its stand-ins: stop() blocks for
// 3 s, then still logs, reads the stop reason and publishes) run through every command that
// runs pipelines: none may crash, and each names the node it abandoned.
#include <vita_test/process.hpp>
#include <vita_test/simulated_session.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";
const std::string kStandIns = std::string(VITA_TEST_PLUGIN_DIR) + "/stand-ins";
const std::string kAbandoned = "did not stop within stop_deadline_ms (2000 ms) and was abandoned";

// A study whose simulated session has test.stubborn for its robot.
fs::path stubborn_robot_study(const TempDir& dir) {
  vita::test::write_session_with_robot(dir, "test.stubborn", "stubborn");
  return dir.write("study.toml",
                   "[study]\nname = \"stubborn robot\"\nweeks = [\"savouring\"]\nturns = 3\nrupture_threshold = 3\n"
                   "baseline_s = 60\n\n[study.policies]\nrandom = " +
                       vita::test::toml_path(kConfigs / "policies" / "random.toml") +
                       "\n\n[study.simulation]\nsession = \"session.toml\"\npersonas = " +
                       vita::test::toml_path(kConfigs / "simulation" / "personas.toml") +
                       "\ncoachee_personas = [\"storyteller\"]\n");
}

vita::test::CommandResult simulate(const TempDir& dir, int coachees, int jobs) {
  const fs::path study = stubborn_robot_study(dir);
  return run_command("env VITA_PLUGIN_PATH=" + shell_quote(VITA_TEST_PLUGIN_DIR) + " " + shell_quote(VITA_EXE) +
                     " simulate --study " + shell_quote(study.string()) + " --policy random --coachees " +
                     std::to_string(coachees) + " --jobs " + std::to_string(jobs) + " --quiet --out " +
                     shell_quote((dir.path() / "out").string()));
}

void check_reported(const vita::test::CommandResult& r, const std::string& node) {
  INFO(r.out);
  // A crash is 128 + its signal (the shell reports it), -1 if the shell died; a clean refusal is 1.
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("node '" + node + "' " + kAbandoned));
}

}  // namespace

TEST_CASE("vita simulate reports a robot abandoned at the stop deadline and does not crash",
          "[cli][shutdown][abandoned]") {
  TempDir dir;
  const auto r = simulate(dir, 1, 1);
  check_reported(r, "robot");
  CHECK_THAT(r.out, Contains("simulated session S01 week 1 did not complete"));
}

TEST_CASE("vita simulate --jobs 2 goes on running sessions beside abandoned threads, and reports each",
          "[cli][shutdown][abandoned]") {
  TempDir dir;
  // Four sessions two at a time: the abandoned threads wake (3 s into their stop) while the
  // process runs the next sessions.
  const auto r = simulate(dir, 4, 2);
  check_reported(r, "robot");
  for (const char* coachee : {"S01", "S02", "S03", "S04"})
    CHECK_THAT(r.out, Contains(std::string("simulated session ") + coachee + " week 1 did not complete: node 'robot'"));
  const json summary = json::parse(std::ifstream(dir.path() / "out" / "summary.json"));
  CHECK(summary["sessions"].size() == 4);
}

TEST_CASE("vita say reports a speaker abandoned at the stop deadline and does not crash",
          "[cli][shutdown][abandoned]") {
  TempDir dir;
  const auto r = run_command("env VITA_PLUGIN_PATH=" + shell_quote(kStandIns) + " " + shell_quote(VITA_EXE) +
                             " say 'Hello there.' --out " + shell_quote((dir.path() / "hello.wav").string()));
  check_reported(r, "speaker");
  CHECK_FALSE(fs::exists(dir.path() / "hello.wav"));
}

TEST_CASE("vita transcribe reports a recorder abandoned at the stop deadline and does not crash",
          "[cli][shutdown][abandoned]") {
  TempDir dir;
  const fs::path wav = dir.path() / "speech.wav";
  const auto said = run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) +
                                " say 'Good morning, how are you?' --out " + shell_quote(wav.string()));
  INFO(said.out);
  REQUIRE(said.status == 0);
  const auto r = run_command("env VITA_PLUGIN_PATH=" + shell_quote(kStandIns) + " " + shell_quote(VITA_EXE) +
                             " transcribe " + shell_quote(wav.string()));
  check_reported(r, "rec");
}
