// The robot of a shipped pipeline chosen by name: `vita run FILE --robot NAME` (or
// --set pipeline.robot=NAME) runs the same session on another robot file of configs/robots/,
// and a name that is none is refused before anything starts, with the names there are.
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

using Catch::Contains;
using vita::test::run_command;
using vita::test::shell_quote;
namespace fs = std::filesystem;

namespace {

const fs::path kPipelines = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines";

vita::test::CommandResult run_vita(const std::string& args) {
  return run_command("env VITA_PLUGIN_PATH= timeout 120 " + shell_quote(VITA_EXE) + " " + args);
}

}  // namespace

TEST_CASE("vita run --robot runs a shipped pipeline on another robot file", "[robots][cli]") {
  vita::test::TempDir dir;
  // vita-generic.toml says robot = "console": typed answers. The simulated robot needs no
  // one at the keyboard, prints no line, and answers by itself on its own clock.
  const auto r = run_vita("run " + shell_quote((kPipelines / "vita-generic.toml").string()) +
                          " --robot simulated --set session.clock=inputs --coachee S01 --records " +
                          shell_quote((dir.path() / "records").string()) + " </dev/null");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, !Contains("coach: "));
  CHECK_THAT(r.out, Contains("(completed)"));
  for (const auto& record : fs::directory_iterator(dir.path() / "records" / "S01")) {
    const auto turns = vita::test::turns_of(record.path());
    REQUIRE(turns.size() == 8);
    CHECK(turns.front().at("measured") == "simulated");
  }
}

TEST_CASE("an unknown --robot is refused with where it was set and the robots there are", "[robots][cli]") {
  const std::string pipeline = shell_quote((kPipelines / "vita-generic.toml").string());
  for (const std::string& command : {"run " + pipeline, "validate " + pipeline}) {
    INFO(command);
    const auto r = run_vita(command + " --robot qtrobott </dev/null");
    INFO(r.out);
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("--set pipeline.robot=\"qtrobott\": error: pipeline.robot: unknown robot \"qtrobott\""));
    // Every robot file of configs/robots/, in order of name.
    CHECK_THAT(r.out, Contains("robots: console, ") && Contains(", simulated") && Contains(", voice"));
    CHECK_THAT(r.out, Contains("as \"../robots/{robot}.toml\""));
  }
  const auto missing = run_vita("run " + pipeline + " --robot");
  CHECK(missing.status == 2);
  CHECK_THAT(missing.out, Contains("--robot needs a value"));
}
