// Where a whole session writes and how it ends when something outside the tree goes wrong,
// as a lab meets it: the real `vita` binary in a working directory of its own, the shipped
// session files, and a robot of the lab's own (test.faulty_robot) in a file of its own that
// brings its plugin directory.
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

namespace fs = std::filesystem;
namespace vt = vita::test;
using Catch::Contains;
using nlohmann::json;
using vt::shell_quote;
using vt::TempDir;

namespace {

const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";

// Runs `vita ARGS` in `cwd` with `answers` on stdin.
vita::test::CommandResult vita_in(const fs::path& cwd, const std::string& args, const std::string& answers) {
  const fs::path input = cwd / "answers.txt";
  std::ofstream(input) << answers;
  return vt::run_command("cd " + shell_quote(cwd.string()) + " && env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) +
                         " " + args + " < " + shell_quote(input.string()));
}

std::vector<fs::path> sessions_under(const fs::path& records, const std::string& coachee) {
  std::vector<fs::path> found;
  if (fs::exists(records / coachee))
    for (const auto& e : fs::directory_iterator(records / coachee)) found.push_back(e.path());
  return found;
}

// A lab's pipeline: the shipped session with its own robot, whose file names the directory of
// its plugin; the pipeline file sets plugin_paths of its own too.
fs::path faulty_robot_pipeline(const TempDir& dir, const std::string& robot_params) {
  dir.write("lab/robot/robot.toml", std::string("[pipeline]\nplugin_paths = [\"") + VITA_TEST_PLUGIN_DIR + "\"]\n" +
                                        "[[node]]\nid = \"robot\"\nplugin = \"test.faulty_robot\"\nparams = " +
                                        robot_params + "\ninputs = { utterance = \"tree/say\" }\n" +
                                        "[[node]]\nid = \"coachee\"\nplugin = \"sensor.console\"\n"
                                        "params = { stop_at_eof = false }\ninputs = { spoken = \"robot/spoken\" }\n");
  const std::string parts = (kConfigs / "parts").string(), policies = (kConfigs / "policies").string();
  return dir.write("lab/session.toml", "include = [" + json(parts + "/session-nodes.toml").dump() + ", " +
                                           json(parts + "/session-tree.toml").dump() + ", " +
                                           json(policies + "/scripted.toml").dump() + ", " +
                                           json((kConfigs / "language/template.toml").string()).dump() + ", " +
                                           json((kConfigs / "safety/local.toml").string()).dump() +
                                           ", \"robot/robot.toml\"]\n[pipeline]\nname = \"lab\"\nlog_level = "
                                           "\"warn\"\nplugin_paths = [\"plugins\"]\n");
}

// The session of `coachee` with test.faulty_robot (`robot_params`), run to its end: what vita
// printed, and the one record it left (empty when there is not exactly one).
struct Ended {
  vt::CommandResult run;
  fs::path record;
  json meta;
};

Ended session_with_faulty_robot(const TempDir& dir, const std::string& coachee, const std::string& robot_params) {
  Ended e;
  const fs::path pipeline = faulty_robot_pipeline(dir, robot_params);
  e.run = vita_in(dir.path(), "run " + shell_quote(pipeline.string()) + " --coachee " + coachee, vt::kEightAnswers);
  const auto found = sessions_under(dir.path() / "records", coachee);
  if (found.size() == 1) {
    e.record = found[0];
    e.meta = vt::read_json(e.record / "session.json");
  }
  return e;
}

}  // namespace

TEST_CASE("records and models go under the working directory, and vita run says where the record is",
          "[session][records]") {
  TempDir dir;
  const fs::path cwd = dir.path() / "lab";
  fs::create_directories(cwd);
  const std::string coachee = "CWD" + std::to_string(::getpid());
  const auto r = vita_in(
      cwd, "run " + shell_quote((kConfigs / "pipelines/console.toml").string()) + " --coachee " + coachee + " --week 1",
      vt::kEightAnswers);
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto found = sessions_under(cwd / "records", coachee);
  REQUIRE(found.size() == 1);
  CHECK(vt::read_json(found[0] / "session.json")["end_reason"] == "completed");
  CHECK(fs::exists(cwd / "models" / (coachee + ".json")));  // the adaptive policy's model of this coachee
  CHECK_FALSE(fs::exists(fs::path(VITA_SOURCE_DIR) / "records" / coachee));  // nothing in the source tree
  CHECK_FALSE(fs::exists(fs::path(VITA_SOURCE_DIR) / "models" / (coachee + ".json")));
  CHECK_THAT(r.out, Contains("session record: " + found[0].string() + " (completed)"));
}

TEST_CASE("vita run --records and --models put them where the lab says", "[session][records]") {
  TempDir dir;
  const auto r = vita_in(dir.path(),
                         "run " + shell_quote((kConfigs / "pipelines/vita-adaptive.toml").string()) +
                             " --coachee R01 --records study/rec --models " + shell_quote((dir / "m").string()),
                         vt::kEightAnswers);
  INFO(r.out);
  REQUIRE(r.status == 0);
  REQUIRE(sessions_under(dir / "study/rec", "R01").size() == 1);
  CHECK(fs::exists(dir / "m" / "R01.json"));
  CHECK_FALSE(fs::exists(dir / "records"));
  CHECK_FALSE(fs::exists(dir / "models"));
}

TEST_CASE("a robot that cannot say a line ends the session at once, and the record says why", "[session][robot]") {
  TempDir dir;
  // Line 6 is the robot's second decided line (week 1: greeting, introduction, explanation,
  // first question, then one line per answer).
  const auto e = session_with_faulty_robot(dir, "F01", "{ fail_line = 6, error = \"text-to-speech server is down\" }");
  INFO(e.run.out);
  CHECK(e.run.status == 3);  // the tree failed: the session did not happen as the study says
  CHECK_THAT(e.run.out, Contains("robot failed: text-to-speech server is down"));
  REQUIRE_FALSE(e.record.empty());
  CHECK(e.meta["end_reason"] == "robot_failed");
  CHECK(e.meta["end_detail"] == "text-to-speech server is down");
  CHECK(vt::turns_of(e.record).size() == 1);  // the turn whose line was said; the next one's was not
  CHECK_THAT(e.run.out,
             Contains("session record: " + e.record.string() + " (robot_failed: text-to-speech server is down)"));
}

TEST_CASE("a robot's request_stop reason is printed and kept in the record", "[session][robot]") {
  TempDir dir;
  const auto e = session_with_faulty_robot(
      dir, "F02", "{ fail_line = 5, failure = \"stop\", error = \"battery low, shutting down\" }");
  INFO(e.run.out);
  CHECK(e.run.status == 0);  // a node may end a run, as the end of input does
  CHECK_THAT(e.run.out, Contains("stop requested: robot: battery low, shutting down"));
  REQUIRE_FALSE(e.record.empty());
  CHECK(e.meta["end_reason"] == "stopped before the session ended");
  CHECK(e.meta["end_detail"] == "stop requested: robot: battery low, shutting down");
}

TEST_CASE("a study file that still says where records go is refused, naming the pipeline's keys",
          "[session][records]") {
  TempDir dir;
  // The old way, two levels down so that it would have written into this test's directory.
  const auto study = dir.write("a/b/study.toml", "[study]\nweeks = [\"savouring\"]\nrecords = \"../../records\"\n");
  const auto r = vita_in(dir.path(),
                         "run " + shell_quote((kConfigs / "pipelines/vita-prescripted.toml").string()) +
                             " --coachee S01 --set " + shell_quote("session.study=\"" + study.string() + "\""),
                         vt::kEightAnswers);
  INFO(r.out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains(study.string() + ":3: study.records: no longer read") &&
                        Contains("[pipeline] records, vita run --records DIR"));
  CHECK_FALSE(fs::exists(dir / "records"));
}

TEST_CASE("a study value of the wrong type or out of range is refused, naming file, line and key",
          "[session][records]") {
  TempDir dir;
  struct Case {
    const char* value;  // the line that makes the study wrong, the file's third
    const char* expect;
  };
  const std::vector<Case> cases = {
      {"turns = \"eight\"", ":3: study.turns: expected an integer >= 1"},
      {"turns = 0", ":3: study.turns: expected an integer >= 1"},
      // More than an int holds once was taken, wrapped round to a negative count.
      {"turns = 4294967304", ":3: study.turns: expected an integer >= 1"},
      {"rupture_threshold = -1", ":3: study.rupture_threshold: expected an integer >= 0"},
      {"baseline_s = \"a minute\"", ":3: study.baseline_s: expected seconds >= 0"},
      // NaN is not less than 0, and was taken as a baseline that never ends.
      {"baseline_s = nan", ":3: study.baseline_s: expected seconds >= 0"},
  };
  for (const auto& c : cases) {
    const auto study = dir.write("study.toml", std::string("[study]\nweeks = [\"savouring\"]\n") + c.value + "\n");
    const auto r = vita_in(dir.path(),
                           "run " + shell_quote((kConfigs / "pipelines/vita-prescripted.toml").string()) +
                               " --coachee S01 --set " + shell_quote("session.study=\"" + study.string() + "\""),
                           vt::kEightAnswers);
    INFO(c.value << "\n" << r.out);
    CHECK(r.status != 0);
    CHECK_THAT(r.out, Contains(study.string() + c.expect));
  }
}
