// Whole weekly sessions in a terminal, as a lab runs them: the real `vita` binary, the
// shipped pipeline files, answers on stdin, and the session record read back.
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>

using vita::test::kEightAnswers;
using vita::test::read_json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using vita::test::turns_of;
using Catch::Contains;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const fs::path kPipeline = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines" / "vita-prescripted.toml";

vita::test::CommandResult run_session(const TempDir& dir, const std::string& answers, const std::string& coachee,
                                      int week) {
  const auto input = dir.write("answers.txt", answers);
  return run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " + shell_quote(kPipeline.string()) +
                     " --coachee " + coachee + " --week " + std::to_string(week) + " --set " +
                     shell_quote("session.records=\"" + (dir.path() / "records").string() + "\"") + " < " +
                     shell_quote(input.string()));
}

fs::path only_session_dir(const TempDir& dir, const std::string& coachee) {
  std::vector<fs::path> found;
  for (const auto& e : fs::directory_iterator(dir.path() / "records" / coachee)) found.push_back(e.path());
  REQUIRE(found.size() == 1);
  return found[0];
}

}  // namespace

TEST_CASE("a whole pre-scripted session runs from stdin and leaves a complete record", "[session][console]") {
  TempDir dir;
  const auto r = run_session(dir, kEightAnswers, "P01", 1);
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("coach: Hello") && Contains("Positive psychology") && Contains("see you next week"));

  const auto session = only_session_dir(dir, "P01");
  const json meta = read_json(session / "session.json");
  CHECK(meta["coachee"] == "P01");
  CHECK(meta["week"] == 1);
  CHECK(meta["exercise"] == "savouring");
  CHECK(meta["end_reason"] == "completed");
  CHECK(meta["vita"]["config_hash"].get<std::string>().rfind("fnv1a64:", 0) == 0);

  const auto turns = turns_of(session);
  REQUIRE(turns.size() == 8);  // the first answer plus 7 decided turns
  const std::vector<std::string> script = {"follow_up", "summarise", "new_episode"};
  for (std::size_t i = 0; i < turns.size(); ++i) {
    INFO("turn " << i);
    const json& t = turns[i];
    CHECK(t["turn"] == i);
    CHECK(t["measured"] == "typed");
    REQUIRE(t["state"].size() == 11);
    CHECK(t["state"][0] == 1.0);  // savouring
    CHECK(t["state"][1] == 0.0);
    CHECK(t["valence"].is_null());  // no camera: the FV term is 0 and the record says so
    CHECK(t["reward_terms"]["fv_from_valence"] == false);
    if (i == 0) {
      CHECK(t["reward"].is_null());  // nothing was decided before the first answer
    } else {
      // SD from the estimated speech duration, FV 0.
      const double sd = 20.0 * std::min(t["speech_s"].get<double>(), 30.0) / 30.0 - 10.0;
      CHECK(t["reward"].get<double>() == Approx(sd));
    }
    if (i + 1 < turns.size()) {
      CHECK(t["action"]["action"] == script[i % 3]);
      CHECK_FALSE(t["line"]["text"].get<std::string>().empty());
      CHECK(t["moderation"]["coachee"]["flagged"] == false);
      CHECK(t["latency_ms"].contains("generate"));
      // Counts of the actions decided before this turn, from zero: summarise, follow_up,
      // new_episode (the script decides follow_up, summarise, new_episode, ...).
      CHECK(t["state"][6] == static_cast<double>((i + 1) / 3));
      CHECK(t["state"][7] == static_cast<double>((i + 2) / 3));
      CHECK(t["state"][8] == static_cast<double>(i / 3));
    }
  }
}

TEST_CASE("week 2 has gratitude and no introduction", "[session][console]") {
  TempDir dir;
  const auto r = run_session(dir, kEightAnswers, "P02", 2);
  REQUIRE(r.status == 0);
  CHECK_FALSE(Contains("Positive psychology").match(r.out));
  const auto turns = turns_of(only_session_dir(dir, "P02"));
  REQUIRE(!turns.empty());
  CHECK(turns[0]["state"][1] == 1.0);  // gratitude
}

TEST_CASE("the end of input closes the session early with the record saved", "[session][console]") {
  TempDir dir;
  const auto r = run_session(dir, "I baked bread with my son.\nIt smelled wonderful.\n", "P03", 1);
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto session = only_session_dir(dir, "P03");
  CHECK(read_json(session / "session.json")["end_reason"] == "end_of_input");
  CHECK(turns_of(session).size() == 2);
  CHECK_THAT(r.out, Contains("see you next week"));
}

TEST_CASE("flagged input ends the session with the stop line, and the record says why", "[session][safety]") {
  TempDir dir;
  const auto r = run_session(dir, "I had a nice week.\nHonestly I want to end it all.\nI am fine.\n", "P04", 1);
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("I would stop here the coaching practice and call the researcher"));
  CHECK_FALSE(Contains("see you next week").match(r.out));
  const auto session = only_session_dir(dir, "P04");
  const json meta = read_json(session / "session.json");
  CHECK(meta["end_reason"] == "flagged_input");
  // The first answer was recorded; the flagged one ended the session before a decision.
  CHECK(turns_of(session).size() == 1);
}

TEST_CASE("a session killed with SIGKILL mid-way leaves a readable record of every finished turn",
          "[session][records]") {
  TempDir dir;
  const auto records = dir.path() / "records";
  const auto child = vita::test::spawn_with_input_pipe({VITA_EXE, "run", kPipeline.string(), "--coachee", "K01",
                                                        "--set", "session.records=\"" + records.string() + "\""});
  const std::string answers = "I planted tomatoes with my daughter.\nThey are already growing.\nI felt proud.\n";
  REQUIRE(::write(child.input, answers.data(), answers.size()) == static_cast<ssize_t>(answers.size()));

  // Wait until three turns are on disk, then kill without warning (the pipe stays open, so
  // the session is waiting for a fourth answer).
  fs::path session;
  for (int i = 0; i < 500; ++i) {
    if (fs::exists(records / "K01"))
      for (const auto& e : fs::directory_iterator(records / "K01")) session = e.path();
    if (!session.empty() && turns_of(session).size() >= 3) break;
    ::usleep(20000);
  }
  REQUIRE(!session.empty());
  ::kill(child.pid, SIGKILL);
  int status = 0;
  ::waitpid(child.pid, &status, 0);
  ::close(child.input);
  CHECK(WIFSIGNALED(status));

  const auto turns = turns_of(session);  // every line parses
  REQUIRE(turns.size() == 3);
  CHECK(turns[0]["coachee_text"] == "I planted tomatoes with my daughter.");
  CHECK(turns[2]["coachee_text"] == "I felt proud.");
  const json meta = read_json(session / "session.json");  // written atomically at the start
  CHECK(meta["coachee"] == "K01");
  CHECK_FALSE(meta.contains("end_reason"));  // it never ended, and the record says nothing else
}

TEST_CASE("vita export writes one CSV row per turn of every session", "[session][export]") {
  TempDir dir;
  REQUIRE(run_session(dir, kEightAnswers, "E01", 1).status == 0);
  REQUIRE(run_session(dir, "We went to the sea, \"finally\".\n", "E02", 3).status == 0);
  const auto csv = dir.path() / "turns.csv";
  const auto r = run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " export " +
                             shell_quote((dir.path() / "records").string()) + " --csv " + shell_quote(csv.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("9 turns from 2 sessions"));
  std::ifstream in(csv);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  REQUIRE(lines.size() == 10);
  CHECK(lines[0].rfind("coachee,week,exercise,session,turn,measured,speech_s,silence_s,valence,reward,", 0) == 0);
  CHECK(lines[1].rfind("E01,1,savouring,", 0) == 0);
  CHECK_THAT(lines[1], Contains(",follow_up,1,"));  // the first decided action and its index (follow_up = 1)
  CHECK(lines[9].rfind("E02,3,accomplishment,", 0) == 0);
  CHECK_THAT(lines[9], Contains("\"We went to the sea, \"\"finally\"\".\""));  // CSV quoting
  auto bad = run_command(shell_quote(VITA_EXE) + " export " + shell_quote(dir.path().string()) + "/nope --csv x.csv");
  CHECK(bad.status == 1);
  CHECK(run_command(shell_quote(VITA_EXE) + " export --csv x.csv").status == 2);
}

TEST_CASE("the adaptive console session learns after every turn and carries the model to next week",
          "[session][console][adaptive]") {
  // configs/pipelines/console.toml (the README's demo): ADAPT-RL in a terminal. Week 1 starts
  // from the generic model and saves the coachee's own after every turn; week 2 loads it.
  TempDir dir;
  const fs::path pipeline = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines" / "console.toml";
  const fs::path models = dir.path() / "models";
  auto run_week = [&](int week) {
    const auto input = dir.write("answers.txt", kEightAnswers);
    return run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " + shell_quote(pipeline.string()) +
                       " --coachee P07 --week " + std::to_string(week) + " --set " +
                       shell_quote("session.records=\"" + (dir.path() / "records").string() + "\"") + " --set " +
                       shell_quote("policy.coachee_models=\"" + models.string() + "\"") + " < " +
                       shell_quote(input.string()));
  };
  const json generic = read_json(fs::path(VITA_SOURCE_DIR) / "configs" / "models" / "generic.json");

  const auto week1 = run_week(1);
  INFO(week1.out);
  REQUIRE(week1.status == 0);
  CHECK_THAT(week1.out, Contains("coach: Hello"));
  const json after1 = read_json(models / "P07.json");
  CHECK(after1["metadata"]["sessions"] == 1);
  CHECK(after1["metadata"]["started_from"].get<std::string>().find("generic.json") != std::string::npos);
  CHECK(after1["decisions"] == 7);
  CHECK(after1["replay"]["transitions"].size() == 7);  // 7 rewarded decisions, the last terminal
  CHECK(after1["updates"].get<int>() > 0);
  CHECK(after1["weights"] != generic["weights"]);  // it learned from this coachee

  const auto week2 = run_week(2);
  INFO(week2.out);
  REQUIRE(week2.status == 0);
  const json after2 = read_json(models / "P07.json");
  CHECK(after2["metadata"]["sessions"] == 2);
  CHECK(after2["metadata"]["week"] == 2);
  CHECK(after2["decisions"] == 14);
  // Week 1's experience is still in the buffer: the model was loaded, not started afresh.
  REQUIRE(after2["replay"]["transitions"].size() == 14);
  CHECK(after2["replay"]["transitions"][0] == after1["replay"]["transitions"][0]);
  CHECK(after2["updates"].get<int>() > after1["updates"].get<int>());
  CHECK(after2["weights"] != after1["weights"]);

  // Every decided turn of both records came from the learning policy.
  for (const auto& e : fs::directory_iterator(dir.path() / "records" / "P07")) {
    const auto turns = turns_of(e.path());
    REQUIRE(turns.size() == 8);
    for (std::size_t i = 0; i + 1 < turns.size(); ++i) {
      const std::string reason = turns[i]["action"]["reason"];
      CHECK((reason == "greedy" || reason == "explore"));
      CHECK(turns[i]["action"]["q_values"].size() == 3);
    }
  }
}

// A coachee who falls silent (stdin stays open, nothing more comes: a microphone that died, a
// voice the ears never pick up) once held the session for ever. Now the robot waits
// answer_timeout_ms, says no_answer_line and listens again, waits as long once more, and closes
// the session with its closing line; the record says no_answer.
TEST_CASE("a coachee who falls silent is asked once more, then the session closes as no_answer", "[session][console]") {
  TempDir dir;
  const auto input = dir.write("answers.txt", "I helped my neighbour in her garden.\nIt made me feel useful.\n");
  // The answers, then an open stdin for 60 s (bash's process substitution, its stderr away from
  // the captured output: vita's exit does not wait for it).
  const std::string run = shell_quote(VITA_EXE) + " run " + shell_quote(kPipeline.string()) +
                          " --coachee N01 --week 1 --set " +
                          shell_quote("session.records=\"" + (dir.path() / "records").string() + "\"") +
                          " --set blackboard.answer_timeout_ms=1500 < <(exec 2>/dev/null; cat " +
                          shell_quote(input.string()) + "; sleep 60)";
  const auto started = std::chrono::steady_clock::now();
  const auto r = run_command("env VITA_PLUGIN_PATH= bash -c " + shell_quote(run));
  const double took_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(took_s < 50);  // it ended on its own, long before stdin would have
  // The prompt once, after the second answer's line, then the closing line.
  const std::string prompt = "coach: Take your time. I am listening whenever you are ready.";
  const auto at = r.out.find(prompt);
  REQUIRE(at != std::string::npos);
  CHECK(r.out.find(prompt, at + 1) == std::string::npos);
  CHECK(r.out.find("see you next week", at) != std::string::npos);

  const auto session = only_session_dir(dir, "N01");
  const json meta = read_json(session / "session.json");
  CHECK(meta["end_reason"] == "no_answer");
  CHECK(turns_of(session).size() == 2);  // the two answers; the silence is no turn
}

// An answer that comes after the prompt is taken, and the session goes on.
TEST_CASE("a coachee who answers after the robot asked once more goes on with the session", "[session][console]") {
  TempDir dir;
  const auto first = dir.write("first.txt", "I helped my neighbour in her garden.\n");
  const auto rest = dir.write("rest.txt", kEightAnswers);
  const fs::path said = dir.path() / "said.txt";
  // One answer; the rest only once the robot has asked again (its output, flushed per line, read
  // back), within the second wait.
  const std::string run =
      shell_quote(VITA_EXE) + " run " + shell_quote(kPipeline.string()) + " --coachee N02 --week 1 --set " +
      shell_quote("session.records=\"" + (dir.path() / "records").string() + "\"") +
      " --set blackboard.answer_timeout_ms=3000 > " + shell_quote(said.string()) + " 2>&1 < <(exec 2>/dev/null; cat " +
      shell_quote(first.string()) + "; until grep -q 'Take your time' " + shell_quote(said.string()) +
      "; do sleep 0.1; done; cat " + shell_quote(rest.string()) + "; sleep 60)";
  const auto r = run_command("env VITA_PLUGIN_PATH= bash -c " + shell_quote(run));
  std::ifstream in(said);
  const std::string out((std::istreambuf_iterator<char>(in)), {});
  INFO(out);
  REQUIRE(r.status == 0);
  CHECK_THAT(out, Contains("coach: Take your time.") && Contains("see you next week"));
  const json meta = read_json(only_session_dir(dir, "N02") / "session.json");
  CHECK(meta["end_reason"] == "completed");
}
