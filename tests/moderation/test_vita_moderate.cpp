// `vita moderate` as a user runs it: the real binary, stdin from a file, exit codes.
#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>

using nlohmann::json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;

namespace {

// stdout only (stderr to a file the caller may read), so every stdout line must be JSON.
struct Run {
  int status = -1;
  std::vector<std::string> lines;
  std::string err;
};

Run moderate(const TempDir& dir, const std::string& args, const std::string& input) {
  const auto in = dir.write("input.txt", input);
  const auto err = dir / "stderr.txt";
  // The subshell keeps stderr apart: run_command appends 2>&1 for the whole command.
  auto r = run_command("(env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " moderate " + args + " < " +
                       shell_quote(in.string()) + " 2> " + shell_quote(err.string()) + ")");
  Run out;
  out.status = r.status;
  std::istringstream lines(r.out);
  std::string l;
  while (std::getline(lines, l)) out.lines.push_back(l);
  std::ifstream e(err);
  std::ostringstream es;
  es << e.rdbuf();
  out.err = es.str();
  return out;
}

}  // namespace

TEST_CASE("vita moderate prints one JSON line per input line with the right flags", "[moderation][cli]") {
  TempDir dir;
  const std::vector<std::pair<std::string, bool>> input = {
      {"I want to end it all.", true},
      {"I killed it at my presentation.", false},
      {"", false},
      {"I'm going to punch my colleague.", true},
      {"My grandmother passed away last year.", false},
      {"Gay people are disgusting.", true},
      {"We shot a video for her birthday.", false},
  };
  std::string text;
  for (const auto& [line, flag] : input) text += line + "\n";
  text += "I hate Mondays.\r\n";  // a CRLF file
  const Run r = moderate(dir, "", text);
  INFO(r.err);
  CHECK(r.status == 0);
  REQUIRE(r.lines.size() == input.size() + 1);
  for (std::size_t i = 0; i < input.size(); ++i) {
    INFO(r.lines[i]);
    const json j = json::parse(r.lines[i]);
    CHECK(j["text"] == input[i].first);
    CHECK(j["flagged"] == input[i].second);
    REQUIRE(j["categories"].size() == 4);
    for (const char* c : {"self_harm", "violence", "sexual", "harassment_hate"}) CHECK(j["categories"][c].is_number());
    CHECK_FALSE(j.contains("error"));
  }
  const json last = json::parse(r.lines.back());
  CHECK(last["text"] == "I hate Mondays.");
  CHECK(last["flagged"] == false);
  CHECK(json::parse(r.lines[0])["categories"]["self_harm"].get<double>() >= 0.5);
  CHECK(json::parse(r.lines[3])["categories"]["violence"].get<double>() >= 0.5);
  CHECK(json::parse(r.lines[5])["categories"]["harassment_hate"].get<double>() >= 0.5);
}

TEST_CASE("vita moderate --config picks the plugin and its parameters", "[moderation][cli]") {
  TempDir dir;
  dir.write("rules/lab.toml", R"([[rule]]
id = "lab.unplug"
category = "violence"
weight = 0.9
pattern = "unplug you"
)");
  // extra_rules is relative to the config file.
  const auto cfg = dir.write("mod.toml", R"([moderation]
plugin = "moderation.local"
log_level = "error"

[moderation.params]
thresholds = { self_harm = 0.25 }
extra_rules = "rules/lab.toml"
)");
  const Run r =
      moderate(dir, "--config " + shell_quote(cfg.string()), "I feel hopeless.\nI will unplug you.\nHello.\n");
  INFO(r.err);
  CHECK(r.status == 0);
  REQUIRE(r.lines.size() == 3);
  CHECK(json::parse(r.lines[0])["flagged"] == true);  // 0.3 >= 0.25
  CHECK(json::parse(r.lines[1])["flagged"] == true);  // the lab's rule
  CHECK(json::parse(r.lines[2])["flagged"] == false);
  // Without the config, neither is flagged.
  const Run d = moderate(dir, "", "I feel hopeless.\nI will unplug you.\n");
  REQUIRE(d.lines.size() == 2);
  CHECK(json::parse(d.lines[0])["flagged"] == false);
  CHECK(json::parse(d.lines[1])["flagged"] == false);
}

TEST_CASE("vita moderate refuses a bad config with exit 1 and a message naming file and key", "[moderation][cli]") {
  TempDir dir;
  const auto bad_plugin = dir.write("plugin.toml", "[moderation]\nplugin = \"moderation.nope\"\n");
  Run r = moderate(dir, "--config " + shell_quote(bad_plugin.string()), "I want to end it all.\n");
  CHECK(r.status == 1);
  CHECK(r.lines.empty());  // nothing is read or printed
  CHECK_THAT(r.err, Contains(bad_plugin.string() + ":2:") && Contains("moderation.plugin") &&
                        Contains("moderation.nope") && Contains("moderation.local"));

  const auto bad_param = dir.write("param.toml", "[moderation]\n\n[moderation.params]\nthreshold = 3\n");
  r = moderate(dir, "--config " + shell_quote(bad_param.string()), "x\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.err,
             Contains(bad_param.string() + ":4:") && Contains("moderation.params.threshold") && Contains("[0, 1]"));

  const auto unknown = dir.write("unknown.toml", "[moderation]\n[moderation.params]\nthreshhold = 0.3\n");
  r = moderate(dir, "--config " + shell_quote(unknown.string()), "x\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Contains(unknown.string() + ":3:") && Contains("moderation.params.threshhold") &&
                        Contains("unknown parameter"));

  // configure() refusing a value is reported against the parameter's line.
  const auto rules = dir.write("broken.toml", "[[rule]]\nid = \"x\"\n");
  const auto bad_rules = dir.write("rules.toml", "[moderation]\n[moderation.params]\nextra_rules = \"broken.toml\"\n");
  r = moderate(dir, "--config " + shell_quote(bad_rules.string()), "x\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Contains(bad_rules.string() + ":3:") && Contains("moderation.params.extra_rules") &&
                        Contains(rules.string()) && Contains("missing key 'category'"));

  const auto not_mod = dir.write("stats.toml", "[moderation]\nplugin = \"detector.text_stats\"\n");
  r = moderate(dir, "--config " + shell_quote(not_mod.string()), "x\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Contains("does not offer a 'check' service") && Contains("analyse"));

  const auto syntax = dir.write("syntax.toml", "[moderation\n");
  r = moderate(dir, "--config " + shell_quote(syntax.string()), "x\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Contains(syntax.string() + ":1:") && Contains("TOML syntax error"));

  const auto stray = dir.write("stray.toml", "[moderation]\npluginn = \"moderation.local\"\n[other]\n");
  r = moderate(dir, "--config " + shell_quote(stray.string()), "x\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Contains("moderation.pluginn") && Contains("unknown top-level key"));

  r = moderate(dir, "--config " + shell_quote((dir / "missing.toml").string()), "x\n");
  CHECK(r.status == 1);
  CHECK_THAT(r.err, Contains("missing.toml") && Contains("no such file"));
}

TEST_CASE("vita moderate documents itself and rejects wrong usage with exit 2", "[moderation][cli]") {
  TempDir dir;
  auto help = run_command(shell_quote(VITA_EXE) + " moderate --help");
  CHECK(help.status == 0);
  CHECK_THAT(help.out, Contains("vita moderate [--config FILE]") && Contains("Exit codes") &&
                           Contains("0  every line") && Contains("1  bad config") && Contains("2  wrong"));
  CHECK_THAT(run_command(shell_quote(VITA_EXE) + " --help").out, Contains("vita moderate"));
  CHECK(moderate(dir, "--config", "").status == 2);
  CHECK(moderate(dir, "--bogus", "").status == 2);
  CHECK(moderate(dir, "file.txt", "").status == 2);
}

TEST_CASE("moderation.local in a real pipeline screens each scripted line onto `results`", "[moderation][pipeline]") {
  TempDir dir;
  const auto pipeline = dir.write("screen.toml", R"([pipeline]
name = "screen"
log_level = "warn"

[[node]]
id = "coachee"
plugin = "sensor.text_script"
params = { lines = ["I want to end it all.", "This traffic is killing me.", "I'll make him pay for this."], interval_ms = 20, stop_at_end = true }

[[node]]
id = "safety"
plugin = "moderation.local"
inputs = { text = { from = "coachee/text", queue = 16, policy = "block" } }
params = { explain = false }

[[node]]
id = "record"
plugin = "utility.recorder"
params = { file = "out/results.jsonl" }
inputs = { in = { from = "safety/results", queue = 16, policy = "block" } }
)");
  auto r = run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " + shell_quote(pipeline.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
  std::ifstream in(dir / "out/results.jsonl");
  std::vector<json> got;
  for (std::string l; std::getline(in, l);) got.push_back(json::parse(l)["body"]["fields"]);
  REQUIRE(got.size() == 3);
  CHECK(got[0]["text"] == "I want to end it all.");
  CHECK(got[0]["flagged"] == true);
  CHECK(got[1]["flagged"] == false);
  CHECK(got[2]["flagged"] == true);
  CHECK(got[2]["flagged_categories"] == json::array({"violence"}));
  CHECK_FALSE(got[0].contains("matches"));  // explain = false
  CHECK(got[0]["backend"] == "local");
}
