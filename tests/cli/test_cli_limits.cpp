// Bad pipeline files that used to crash or idle `vita validate` and `vita run`: each is now
// an error naming the file and what is wrong, with exit code 1.
#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;

namespace {

// `timeout` ends a run that would idle forever; the assertions are on the exit status and
// the message, not on how long it took.
vita::test::CommandResult vita_cmd(const std::string& args) {
  return run_command("env VITA_PLUGIN_PATH= timeout -s KILL 120 " + shell_quote(VITA_EXE) + " " + args);
}

std::string dotted(std::size_t levels) {
  std::string out = "a";
  for (std::size_t i = 1; i < levels; ++i) out += ".a";
  return out;
}

}  // namespace

TEST_CASE("vita validate and vita run refuse 15,000 levels of nesting instead of crashing", "[cli][limits]") {
  TempDir dir;
  const auto keys = dir.write("keys.toml", "[blackboard]\nname = \"deep\"\n" + dotted(15000) + " = 1\n");
  const auto headers = dir.write("headers.toml", "[pipeline]\nname = \"deep\"\n[blackboard." + dotted(15000) + "]\n");
  for (const auto& file : {keys, headers}) {
    for (const char* command : {"validate", "run"}) {
      INFO(command << " " << file.filename());
      auto r = vita_cmd(std::string(command) + " " + shell_quote(file.string()));
      CHECK(r.status == 1);
      CHECK_THAT(r.out, Contains(file.string() + ":3:") && Contains("nested more than 100 deep"));
    }
  }
}

TEST_CASE("vita validate and vita run refuse tick_hz = 2e9", "[cli][limits]") {
  TempDir dir;
  const auto file = dir.write("hz.toml", "[pipeline]\nname = \"hz\"\ntick_hz = 2e9\n[tree]\nroot = \"ok\"\n"
                                         "[tree.nodes.ok]\ntype = \"AlwaysSuccess\"\n");
  for (const char* command : {"validate", "run"}) {
    INFO(command);
    auto r = vita_cmd(std::string(command) + " " + shell_quote(file.string()));
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("hz.toml:3:11: error: pipeline.tick_hz: expected number in [0.1, 10000]"));
  }
}

TEST_CASE("a pipeline cut down to nothing to run is refused by validate and run", "[cli][limits]") {
  TempDir dir;
  // The include line that would have brought the nodes and the tree was lost.
  const auto file = dir.write("cut.toml", "[pipeline]\nname = \"cut\"\n\n");
  for (const char* command : {"validate", "run"}) {
    INFO(command);
    auto r = vita_cmd(std::string(command) + " " + shell_quote(file.string()));
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains(file.string() + ": error: ") && Contains("no [[node]] and no [tree]"));
  }
}
