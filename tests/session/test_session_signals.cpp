// Signals and a closed stdout, as a terminal, a service manager or a shell pipe deliver them to
// a real `vita run` of a shipped console session: SIGINT, SIGTERM and SIGHUP stop it cleanly
// from the first instant of main, and `| head` closing stdout ends the session with a record
// that says so.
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
#include <string>
#include <thread>

using vita::test::kEightAnswers;
using vita::test::read_json;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const fs::path kPipelines = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines";

// A `vita run` of the pre-scripted console session whose stdin stays open and silent (the
// session waits for the coachee's first answer), stdout and stderr to files.
struct SessionProcess {
  pid_t pid = -1;
  int stdin_fd = -1;
};

SessionProcess spawn_session(const TempDir& dir, const std::string& coachee) {
  int to_child[2], exec_done[2];
  REQUIRE(::pipe(to_child) == 0);
  // Closed on a successful exec: once it reads EOF, the child is vita, no longer this test.
  REQUIRE(::pipe2(exec_done, O_CLOEXEC) == 0);
  const std::string records = "session.records=\"" + (dir.path() / "records").string() + "\"";
  const std::string out = (dir.path() / ("out-" + coachee + ".txt")).string();
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::dup2(to_child[0], 0);
    ::close(to_child[1]);
    ::close(exec_done[0]);
    const int log = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(log, 1);
    ::dup2(log, 2);
    ::unsetenv("VITA_PLUGIN_PATH");
    const std::string pipeline = (kPipelines / "vita-prescripted.toml").string();
    ::execl(VITA_EXE, VITA_EXE, "run", pipeline.c_str(), "--coachee", coachee.c_str(), "--set", records.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(to_child[0]);
  ::close(exec_done[1]);
  char byte;
  while (::read(exec_done[0], &byte, 1) > 0) {
  }
  ::close(exec_done[0]);
  return {child, to_child[1]};
}

// Whether `pid` blocks every one of `signals` (its SigBlk in /proc).
bool blocks_signals(pid_t pid, std::initializer_list<int> signals) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("SigBlk:", 0) == 0) {
      const unsigned long long mask = std::stoull(line.substr(7), nullptr, 16);
      for (int s : signals)
        if (!(mask & (1ull << (s - 1)))) return false;
      return true;
    }
  return false;
}

struct Ended {
  int status = 0;
  std::vector<fs::path> records;
  std::string output;
};

Ended wait_for(const TempDir& dir, SessionProcess& p, const std::string& coachee) {
  Ended e;
  REQUIRE(::waitpid(p.pid, &e.status, 0) == p.pid);
  ::close(p.stdin_fd);
  std::ifstream out(dir.path() / ("out-" + coachee + ".txt"));
  e.output.assign(std::istreambuf_iterator<char>(out), {});
  if (fs::exists(dir.path() / "records" / coachee))
    for (const auto& r : fs::directory_iterator(dir.path() / "records" / coachee)) e.records.push_back(r.path());
  return e;
}

const char* name_of(int sig) { return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "SIGHUP"; }

}  // namespace

TEST_CASE("SIGINT, SIGTERM and SIGHUP from the first instant of vita run end it cleanly", "[session][signals]") {
  const int sig = GENERATE(SIGINT, SIGTERM, SIGHUP);
  // From the first instant of main (load, validate, start) into the session itself.
  const int delay_ms = GENERATE(0, 1, 3, 10, 30, 100, 300);
  TempDir dir;
  const std::string coachee = "G" + std::to_string(delay_ms);
  auto p = spawn_session(dir, coachee);
  // main blocks the stop signals before anything else; nothing here waits for more than that.
  bool blocked = false;
  for (int i = 0; i < 5000 && !(blocked = blocks_signals(p.pid, {SIGINT, SIGTERM, SIGHUP})); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (delay_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
  ::kill(p.pid, sig);
  const Ended e = wait_for(dir, p, coachee);
  INFO(name_of(sig) << " " << delay_ms << " ms after main began\n" << e.output);
  CHECK(blocked);
  REQUIRE(WIFEXITED(e.status));
  const int code = WEXITSTATUS(e.status);
  if (e.records.empty()) {
    // Before the session began: nothing ran, and the exit code is the signal's.
    CHECK((code == 128 + sig || code == 0));
    if (code == 128 + sig) CHECK_THAT(e.output, Contains(name_of(sig)));
  } else {
    // The session had begun: its record is closed and names the signal.
    REQUIRE(e.records.size() == 1);
    CHECK(code == 0);
    const json meta = read_json(e.records[0] / "session.json");
    CHECK(meta.value("end_reason", "") == "stopped before the session ended");
    CHECK_THAT(meta.value("end_detail", ""), Contains(name_of(sig)));
  }
}

TEST_CASE("a stop signal mid-session closes the record with an end reason naming it", "[session][signals]") {
  const int sig = GENERATE(SIGHUP, SIGINT, SIGTERM);
  TempDir dir;
  auto p = spawn_session(dir, "M01");
  // The session is under way once the robot has said its first line: the record exists and
  // the tree keeps its directory (record_dir) before the greeting, and then waits for the first
  // answer. (Waiting for session.json raced: the session node writes it before the tree has
  // stored record_dir, and a signal in between left vita run no record to print.)
  const fs::path out = dir.path() / "out-M01.txt";
  bool begun = false;
  for (int i = 0; i < 1000 && !begun; ++i) {
    std::ifstream said(out);
    begun = std::string((std::istreambuf_iterator<char>(said)), {}).find("coach: ") != std::string::npos;
    if (!begun) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  REQUIRE(begun);
  ::kill(p.pid, sig);
  const Ended e = wait_for(dir, p, "M01");
  INFO(e.output);
  REQUIRE(WIFEXITED(e.status));
  CHECK(WEXITSTATUS(e.status) == 0);
  REQUIRE(e.records.size() == 1);
  const json meta = read_json(e.records[0] / "session.json");
  CHECK(meta.value("end_reason", "") == "stopped before the session ended");
  CHECK_THAT(meta.value("end_detail", ""), Contains(std::string("signal: ") + name_of(sig)));
  CHECK_THAT(e.output, Contains("session record:") && Contains(name_of(sig)));
}

TEST_CASE("vita run | head -2: the closed stdout ends the session, and its record says so", "[session][signals]") {
  TempDir dir;
  const auto answers = dir.write("answers.txt", kEightAnswers);
  const std::string run = "env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " +
                          shell_quote((kPipelines / "console.toml").string()) + " --coachee H01 --records " +
                          shell_quote((dir.path() / "records").string()) + " --models " +
                          shell_quote((dir.path() / "models").string()) + " < " + shell_quote(answers.string()) +
                          " 2> " + shell_quote((dir.path() / "err.txt").string());
  // bash, for the exit status of vita rather than of head.
  const auto r = vita::test::run_command("bash -c " + shell_quote(run + " | head -2; exit ${PIPESTATUS[0]}"));
  std::ifstream err(dir.path() / "err.txt");
  const std::string errors(std::istreambuf_iterator<char>(err), {});
  INFO(r.out << "\nstderr:\n" << errors);
  CHECK(r.status == 0);
  std::vector<fs::path> records;
  for (const auto& e : fs::directory_iterator(dir.path() / "records" / "H01")) records.push_back(e.path());
  REQUIRE(records.size() == 1);
  const json meta = read_json(records[0] / "session.json");
  CHECK(meta.value("end_reason", "") == "stopped before the session ended");
  CHECK_THAT(meta.value("end_detail", ""), Contains("stdout closed"));
}
