// The `vita` command line as a user runs it: real processes, exit codes and messages.
#include "vita_cmd.hpp"

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <fstream>

using vita::test::run_command;
using vita::test::vita_cmd;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;

namespace {

const std::string kHeader = std::string("[pipeline]\nname = \"cli\"\nlog_level = \"warn\"\nplugin_paths = [\"") +
                            VITA_TEST_PLUGIN_DIR + "\"]\n";

const std::string kGood = kHeader + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 500.0, count = 3, stop_when_done = true }

[[node]]
id = "sink"
plugin = "test.sink"
inputs = { in = "src/out" }
)";

}  // namespace

TEST_CASE("vita --help and each command's --help document usage and exit codes", "[cli]") {
  auto main_help = vita_cmd("--help");
  CHECK(main_help.status == 0);
  CHECK_THAT(main_help.out, Contains("vita run FILE") && Contains("Exit codes") && Contains("VITA_PLUGIN_PATH"));
  for (const char* command : {"run", "validate", "plugins", "graph"}) {
    auto r = vita_cmd(std::string(command) + " --help");
    INFO(command);
    CHECK(r.status == 0);
    CHECK_THAT(r.out, Contains(std::string("vita ") + command) && Contains("Exit codes"));
  }
  CHECK(vita_cmd("").status == 2);
  auto unknown = vita_cmd("frobnicate");
  CHECK(unknown.status == 2);
  CHECK_THAT(unknown.out, Contains("unknown command 'frobnicate'"));
  CHECK(vita_cmd("run").status == 2);
  CHECK(vita_cmd("run a.toml --bogus").status == 2);
}

TEST_CASE("vita validate prints every error of every file and exits 1, or ok and 0", "[cli][validate]") {
  TempDir dir;
  const auto good = dir.write("good.toml", kGood);
  const auto bad = dir.write("bad.toml", kHeader + R"(
[[node]]
id = "src"
plugin = "test.countr"

[[node]]
id = "sink"
plugin = "test.sink"
params = { delay_ms = "slow" }
inputs = { in = "nowhere/out" }
)");
  auto ok = vita_cmd("validate " + shell_quote(good.string()));
  CHECK(ok.status == 0);
  CHECK_THAT(ok.out, Contains("good.toml: ok"));

  auto r = vita_cmd("validate " + shell_quote(good.string()) + " " + shell_quote(bad.string()));
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("good.toml: ok"));
  CHECK_THAT(r.out, Contains("bad.toml:8:10: error: node[src].plugin: unknown plugin 'test.countr'") &&
                        Contains("test.counter"));
  CHECK_THAT(r.out, Contains("bad.toml:13:23: error: node[sink].params.delay_ms") &&
                        Contains("expected integer in [0, 60000], got \"slow\""));
  CHECK_THAT(r.out, Contains("bad.toml:14:17: error: node[sink].inputs.in: unknown node 'nowhere'"));

  auto overridden = vita_cmd("validate " + shell_quote(good.string()) + " --set src.rate_hz=0");
  CHECK(overridden.status == 1);
  CHECK_THAT(overridden.out, Contains("src.rate_hz") && Contains("in [0.001, 1000000]"));
}

TEST_CASE("vita run refuses a bad file, runs a good one, applies --set and reports a tree failure", "[cli][run]") {
  TempDir dir;
  SECTION("a bad file starts nothing") {
    const auto bad = dir.write("bad.toml", kHeader + "[[node]]\nid = \"x\"\nplugin = \"test.sink\"\n");
    auto r = vita_cmd("run " + shell_quote(bad.string()));
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("required input 'in'") && Contains("nothing was started"));
  }
  SECTION("--set overrides a parameter") {
    const auto log = dir / "sink.log";
    const auto file = dir.write("good.toml", kGood);
    auto r = vita_cmd("run " + shell_quote(file.string()) + " --set src.count=7 --set " +
                      shell_quote("sink.log_file=\"" + log.string() + "\""));
    INFO(r.out);
    CHECK(r.status == 0);
    CHECK_THAT(r.out, Contains("stop requested: src: counted to 7"));  // why the run ended
    std::ifstream in(log);
    int lines = 0;
    for (std::string line; std::getline(in, line);) lines += line.rfind("stopped", 0) == 0 ? 0 : 1;
    CHECK(lines == 7);
  }
  SECTION("a bad --set value is refused with the override named") {
    const auto file = dir.write("good.toml", kGood);
    auto r = vita_cmd("run " + shell_quote(file.string()) + " --set src.count=-4");
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("src.count") && Contains(">= 0"));
  }
  SECTION("a tree that fails exits 3") {
    const auto file = dir.write("tree.toml", kHeader + R"(
[tree]
root = "no"
[tree.nodes.no]
type = "AlwaysFailure"
)");
    auto r = vita_cmd("run " + shell_quote(file.string()));
    CHECK(r.status == 3);
    CHECK_THAT(r.out, Contains("tree failed"));
  }
}

TEST_CASE("vita plugins lists contracts and refused libraries", "[cli][plugins]") {
  auto r = vita_cmd("plugins --path " + shell_quote(VITA_TEST_PLUGIN_DIR));
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Contains("test.counter  [sensor]") && Contains("rate_hz : number = 100.0") &&
                        Contains("outputs:") && Contains("out : record"));
  CHECK_THAT(r.out, Contains("test.echo") && Contains("offers echo(record) -> record"));
  CHECK_THAT(r.out, Contains("test.bad_abi  [refused]") && Contains("ABI"));
  // The real plugins come from the install directory next to the binary.
  CHECK_THAT(r.out, Contains("actuator.console  [actuator]"));

  auto j = vita_cmd("plugins --json --path " + shell_quote(VITA_TEST_PLUGIN_DIR));
  REQUIRE(j.status == 0);
  const auto listing = nlohmann::json::parse(j.out);
  bool found = false;
  for (const auto& e : listing)
    if (e.value("name", "") == "test.typed") {
      found = true;
      CHECK(e["kind"] == "detector");
      CHECK(e["inputs"][0]["name"] == "text");
    }
  CHECK(found);
}

TEST_CASE("vita plugins NAME shows that one plugin, with ranges as the contract says them", "[cli][plugins]") {
  auto r = vita_cmd("plugins test.sink --path " + shell_quote(VITA_TEST_PLUGIN_DIR));
  INFO(r.out);
  CHECK(r.status == 0);
  CHECK_THAT(r.out,
             Contains("test.sink  [") && Contains("inputs:") && Contains("delay_ms : integer = 0 in [0, 60000]"));
  CHECK_FALSE(Contains("test.counter").match(r.out));
  CHECK_FALSE(Contains(".000000").match(r.out));
  auto counter = vita_cmd("plugins test.counter --path " + shell_quote(VITA_TEST_PLUGIN_DIR));
  CHECK_THAT(counter.out, Contains("rate_hz : number = 100.0 in [0.001, 1000000]"));

  auto j = vita_cmd("plugins test.typed --json --path " + shell_quote(VITA_TEST_PLUGIN_DIR));
  REQUIRE(j.status == 0);
  const auto listing = nlohmann::json::parse(j.out);
  REQUIRE(listing.size() == 1);
  CHECK(listing[0]["name"] == "test.typed");

  auto missing = vita_cmd("plugins test.sinc --path " + shell_quote(VITA_TEST_PLUGIN_DIR));
  CHECK(missing.status == 1);
  CHECK_THAT(missing.out, Contains("no plugin 'test.sinc'") && Contains("test.sink") && Contains("actuator.console"));
  CHECK(vita_cmd("plugins test.sink test.counter").status == 2);
}

TEST_CASE("vita graph writes DOT, and SVG through Graphviz", "[cli][graph]") {
  TempDir dir;
  const auto file = dir.write("good.toml", kGood);
  auto r = vita_cmd("graph " + shell_quote(file.string()));
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Contains("digraph \"cli\"") && Contains("\"src\":\"o_out\" -> \"sink\":\"i_in\""));
  const auto svg = dir / "g.svg";
  auto s = vita_cmd("graph " + shell_quote(file.string()) + " --svg " + shell_quote(svg.string()));
  INFO(s.out);
  REQUIRE(s.status == 0);  // .ci/dev.sh installs graphviz
  std::ifstream in(svg);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK_THAT(text, Contains("<svg") && Contains("sink"));
}

TEST_CASE("vita validate refuses a language back-end that cannot say the lines the session tree asks for",
          "[cli][validate][accepts]") {
  // The shipped session tree with a back-end whose contract serves only the decided actions
  // (as language.openai once did): the session would die after its greeting, so validation
  // must say so, naming the node, the kind and where the tree asks for it.
  const std::filesystem::path configs = std::filesystem::path(VITA_SOURCE_DIR) / "configs";
  auto q = [](const std::filesystem::path& p) { return "\"" + p.string() + "\""; };
  TempDir dir;
  const auto file =
      dir.write("decided-only.toml",
                "include = [" + q(configs / "parts/session-nodes.toml") + ", " +
                    q(configs / "parts/session-tree.toml") + ", " + q(configs / "policies/adaptive.toml") + ", " +
                    q(configs / "robots/console.toml") + ", " + q(configs / "safety/local.toml") +
                    "]\n\n[pipeline]\nname = \"decided-only\"\nplugin_paths = [\"" + VITA_PLUGIN_DIR + "\", \"" +
                    VITA_TEST_PLUGIN_DIR + "\"]\n\n[[node]]\nid = \"language\"\nplugin = \"test.decided_language\"\n");
  // Where the tree asks for its scripted lines: the `service` of generate_scripted.
  int line = 0, at = 0;
  bool in_node = false;
  std::ifstream tree(configs / "parts/session-tree.toml");
  for (std::string text; std::getline(tree, text) && !at;) {
    ++line;
    if (text.rfind("[tree.nodes.", 0) == 0) in_node = text == "[tree.nodes.generate_scripted]";
    if (in_node && text.rfind("service = ", 0) == 0) at = line;
  }
  REQUIRE(at > 0);
  auto r = vita_cmd("validate " + shell_quote(file.string()));
  INFO(r.out);
  CHECK(r.status == 1);
  for (const char* kind : {"introduction", "explanation", "first_question", "closing"})
    CHECK_THAT(r.out, Contains("session-tree.toml:" + std::to_string(at)) &&
                          Contains(std::string("node 'language' (test.decided_language) cannot serve action \"") +
                                   kind + "\", which the tree asks 'language/generate' for here"));
  // The decided ones come from the policy's contract, and the back-end serves them all.
  CHECK_FALSE(Contains("\"summarise\"").match(r.out));
  CHECK_FALSE(Contains("\"repair\"").match(r.out));
  // vita run checks the same way before it starts anything.
  auto run = vita_cmd("run " + shell_quote(file.string()) + " < /dev/null");
  CHECK(run.status == 1);
  CHECK_THAT(run.out, Contains("cannot serve action \"introduction\""));

  // The same tree with either shipped back-end validates.
  for (const char* language : {"template", "openai"}) {
    const auto good =
        dir.write(std::string(language) + ".toml",
                  "include = [" + q(configs / "parts/session-nodes.toml") + ", " +
                      q(configs / "parts/session-tree.toml") + ", " + q(configs / "policies/adaptive.toml") + ", " +
                      q(configs / "robots/console.toml") + ", " + q(configs / "safety/local.toml") + ", " +
                      q(configs / "language" / (std::string(language) + ".toml")) + "]\n");
    auto ok = vita_cmd("validate " + shell_quote(good.string()));
    INFO(ok.out);
    CHECK(ok.status == 0);
  }

  auto listing = vita_cmd("plugins --path " + shell_quote(VITA_TEST_PLUGIN_DIR));
  CHECK_THAT(listing.out, Contains("offers generate(record) -> utterance\n      accepts fields.action: summarise "
                                   "follow_up new_episode repair"));
  CHECK_THAT(listing.out, Contains("returns action: summarise follow_up celebrate"));
}

// The shipped session's answer timeout (session-nodes.toml's answer_timeout_ms, waited for by
// session-tree.toml's wait_answer) mistyped on the command line: vita run refused it when it
// built the tree, but vita validate did not build one and said the file was ok.
TEST_CASE("vita validate and vita run refuse a session whose answer timeout is not milliseconds",
          "[cli][validate][blackboard]") {
  const std::filesystem::path configs = std::filesystem::path(VITA_SOURCE_DIR) / "configs";
  auto q = [](const std::filesystem::path& p) { return "\"" + p.string() + "\""; };
  TempDir dir;
  const auto file = dir.write(
      "session.toml", "include = [" + q(configs / "parts/session-nodes.toml") + ", " +
                          q(configs / "parts/session-tree.toml") + ", " + q(configs / "policies/scripted.toml") + ", " +
                          q(configs / "robots/console.toml") + ", " + q(configs / "safety/local.toml") + ", " +
                          q(configs / "language/template.toml") + "]\n");
  // The line of session-tree.toml that names the key.
  int line = 0, at = 0;
  std::ifstream tree(configs / "parts/session-tree.toml");
  for (std::string text; std::getline(tree, text) && !at;)
    if (++line && text == "timeout_ms = \"{answer_timeout_ms}\"") at = line;
  REQUIRE(at > 0);
  auto ok = vita_cmd("validate " + shell_quote(file.string()) + " --set blackboard.answer_timeout_ms=5000");
  INFO(ok.out);
  CHECK(ok.status == 0);
  for (const std::string value : {"soon", "-5", "2.5"}) {
    for (const char* command : {"validate", "run"}) {
      INFO(command << " with answer_timeout_ms=" << value);
      auto r = vita_cmd(std::string(command) + " " + shell_quote(file.string()) + " --set " +
                            shell_quote("blackboard.answer_timeout_ms=" + (value == "soon" ? "\"soon\"" : value)) +
                            " < /dev/null",
                        120);
      INFO(r.out);
      CHECK(r.status == 1);
      const std::string shown = value == "soon" ? "\"soon\"" : value;
      CHECK_THAT(r.out, Contains("wait_answer") && Contains("\"{answer_timeout_ms}\" is " + shown));
      if (std::string(command) == "validate")
        CHECK_THAT(r.out, Contains("session-tree.toml:" + std::to_string(at) + ":"));
    }
  }
}

namespace {

std::string dotted(std::size_t levels) {
  std::string out = "a";
  for (std::size_t i = 1; i < levels; ++i) out += ".a";
  return out;
}

}  // namespace

// Bad pipeline files that used to crash or idle `vita validate` and `vita run`.
TEST_CASE("vita validate and vita run refuse 15,000 levels of nesting instead of crashing", "[cli][limits]") {
  TempDir dir;
  const auto keys = dir.write("keys.toml", "[blackboard]\nname = \"deep\"\n" + dotted(15000) + " = 1\n");
  const auto headers = dir.write("headers.toml", "[pipeline]\nname = \"deep\"\n[blackboard." + dotted(15000) + "]\n");
  for (const auto& file : {keys, headers}) {
    for (const char* command : {"validate", "run"}) {
      INFO(command << " " << file.filename());
      auto r = vita_cmd(std::string(command) + " " + shell_quote(file.string()), 120);
      CHECK(r.status == 1);
      CHECK_THAT(r.out, Contains(file.string() + ":3:") && Contains("nested more than 100 deep"));
    }
  }
}

TEST_CASE("vita validate and vita run refuse tick_hz = 2e9", "[cli][limits]") {
  TempDir dir;
  const auto file = dir.write("hz.toml",
                              "[pipeline]\nname = \"hz\"\ntick_hz = 2e9\n[tree]\nroot = \"ok\"\n"
                              "[tree.nodes.ok]\ntype = \"AlwaysSuccess\"\n");
  for (const char* command : {"validate", "run"}) {
    INFO(command);
    auto r = vita_cmd(std::string(command) + " " + shell_quote(file.string()), 120);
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
    auto r = vita_cmd(std::string(command) + " " + shell_quote(file.string()), 120);
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains(file.string() + ": error: ") && Contains("no [[node]] and no [tree]"));
  }
}
