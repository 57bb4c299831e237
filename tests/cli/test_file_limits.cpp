// Every TOML file VITA reads is held to the same limits as a pipeline: at most 1 MiB, tables
// and arrays nested at most 100 deep. A file past them is refused with an error naming the
// file and the line, through the command or plugin that reads it, never by a crash
// (issue 15: 15,000 levels of dotted keys overflowed the stack). Pipelines themselves are
// tested in tests/config/test_limits.cpp and by "vita validate and vita run refuse 15,000
// levels of nesting" in test_cli.cpp.
#include "vita_cmd.hpp"

#include <vita_test/fuzz.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <functional>

namespace fs = std::filesystem;
using Catch::Contains;
using vita::test::shell_quote;
using vita::test::TempDir;
using vita::test::vita_cmd;
namespace fuzz = vita::test::fuzz;

namespace {

const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";
// 20,000 levels were refused by accident before (some key was unknown); 100,000 overflowed
// the stack of TOML++'s parser in every reader (SIGSEGV), in a 200 KB file.
constexpr std::size_t kLevels[] = {20000, 100000};
constexpr unsigned kKillAfterS = 120;  // a guard against a hang, not a time limit

std::string toml_string(const fs::path& p) { return "\"" + p.string() + "\""; }

// A pipeline of one node, `plugin` with `params` (TOML inline-table entries).
std::string one_node(const std::string& plugin, const std::string& params) {
  return "[pipeline]\nname = \"limits\"\nlog_level = \"warn\"\n\n[[node]]\nid = \"reader\"\nplugin = \"" + plugin +
         "\"\nparams = { " + params + " }\n";
}

// The bad files one reader is given: each way of nesting too deep, and one too large.
struct BadFile {
  std::string what;
  std::string text;
  std::string message;  // what the error says
  bool has_line;        // the error names line 1 of the file
};

std::vector<BadFile> bad_files() {
  std::vector<BadFile> out;
  for (const auto how : fuzz::kEveryNesting)
    for (const std::size_t levels : kLevels)
      out.push_back({std::string(fuzz::name_of(how)) + " " + std::to_string(levels) + " deep",
                     fuzz::deeply_nested_toml(how, levels), "nested more than 100 deep", true});
  out.push_back({"1.5 MiB", fuzz::padded_toml(1536 * 1024), "may be at most 1048576 bytes", false});
  return out;
}

// `run` writes the bad file where the reader looks for it and returns the command's result.
using Reader = std::function<vita::test::CommandResult(const BadFile&, TempDir&, fs::path&)>;
void check_refused(const std::string& reader, const Reader& run) {
  for (const auto& bad : bad_files()) {
    INFO(reader << ", " << bad.what);
    TempDir tmp;
    fs::path file;
    const auto r = run(bad, tmp, file);
    INFO(r.out.substr(0, 4000));
    CHECK(r.status == 1);  // an error, not a signal (-1 here, or a shell's 128+N)
    CHECK_THAT(r.out, Contains(file.string() + (bad.has_line ? ":1:" : ":")) && Contains(bad.message));
  }
}

vita::test::CommandResult run_pipeline(TempDir& tmp, const std::string& plugin, const std::string& params,
                                       const std::string& more = "") {
  const auto pipeline = tmp.write("pipeline.toml", one_node(plugin, params) + more);
  return vita_cmd("run " + shell_quote(pipeline.string()), kKillAfterS);
}

// sensor.simulated_coachee's inputs must be wired for the pipeline to be valid; a session
// node with the shipped study gives them events.
const std::string kCoacheeInputs =
    "inputs = { spoken = \"events/started\", session = \"events/started\" }\n\n[[node]]\nid = \"events\"\n"
    "plugin = \"utility.session\"\nparams = { study = " +
    toml_string(kConfigs / "studies/default.toml") + " }\n";

}  // namespace

TEST_CASE("vita run refuses an exercise file nested too deep or too large (language.template)", "[cli][limits]") {
  check_refused("exercise", [](const BadFile& bad, TempDir& tmp, fs::path& file) {
    file = tmp.write("exercises/savouring.toml", bad.text);
    return run_pipeline(tmp, "language.template", "exercises_dir = " + toml_string(tmp / "exercises"));
  });
}

TEST_CASE("vita run refuses moderation rules nested too deep or too large (moderation.local)", "[cli][limits]") {
  check_refused("rules", [](const BadFile& bad, TempDir& tmp, fs::path& file) {
    file = tmp.write("rules.toml", bad.text);
    return run_pipeline(tmp, "moderation.local", "extra_rules = " + toml_string(file));
  });
}

TEST_CASE("vita moderate refuses a config or rules file nested too deep or too large", "[cli][limits]") {
  check_refused("vita moderate --config", [](const BadFile& bad, TempDir& tmp, fs::path& file) {
    file = tmp.write("moderate.toml", bad.text);
    return vita_cmd("moderate --config " + shell_quote(file.string()) + " < /dev/null", kKillAfterS);
  });
  check_refused("vita moderate extra_rules", [](const BadFile& bad, TempDir& tmp, fs::path& file) {
    file = tmp.write("rules.toml", bad.text);
    const auto config = tmp.write("moderate.toml", "[moderation.params]\nextra_rules = \"rules.toml\"\n");
    return vita_cmd("moderate --config " + shell_quote(config.string()) + " < /dev/null", kKillAfterS);
  });
}

TEST_CASE("vita run refuses a study file nested too deep or too large (utility.session)", "[cli][limits]") {
  check_refused("session study", [](const BadFile& bad, TempDir& tmp, fs::path& file) {
    file = tmp.write("study.toml", bad.text);
    return run_pipeline(tmp, "utility.session",
                        "study = " + toml_string(file) + ", records = " + toml_string(tmp / "records"));
  });
}

TEST_CASE("vita run refuses persona, study and answer files nested too deep or too large (sensor.simulated_coachee)",
          "[cli][limits]") {
  const std::string personas = "personas = " + toml_string(kConfigs / "simulation/personas.toml");
  const std::string answers = "answers_dir = " + toml_string(kConfigs / "simulation/answers");
  const std::string study = "study = " + toml_string(kConfigs / "studies/default.toml");
  check_refused("personas", [&](const BadFile& bad, TempDir& tmp, fs::path& file) {
    file = tmp.write("personas.toml", bad.text);
    return run_pipeline(tmp, "sensor.simulated_coachee",
                        "personas = " + toml_string(file) + ", persona = \"population\", " + answers + ", " + study,
                        kCoacheeInputs);
  });
  check_refused("study", [&](const BadFile& bad, TempDir& tmp, fs::path& file) {
    file = tmp.write("study.toml", bad.text);
    return run_pipeline(tmp, "sensor.simulated_coachee",
                        personas + ", persona = \"population\", " + answers + ", study = " + toml_string(file),
                        kCoacheeInputs);
  });
  check_refused("sentence bank", [&](const BadFile& bad, TempDir& tmp, fs::path& file) {
    file = tmp.write("answers/savouring.toml", bad.text);
    return run_pipeline(
        tmp, "sensor.simulated_coachee",
        personas + ", persona = \"population\", answers_dir = " + toml_string(tmp / "answers") + ", " + study,
        kCoacheeInputs);
  });
}

TEST_CASE("vita simulate refuses a study file nested too deep or too large", "[cli][limits]") {
  check_refused("vita simulate --study", [](const BadFile& bad, TempDir& tmp, fs::path& file) {
    file = tmp.write("study.toml", bad.text);
    return vita_cmd("simulate --study " + shell_quote(file.string()) + " --policy generic --out " +
                        shell_quote((tmp / "out").string()),
                    kKillAfterS);
  });
}
