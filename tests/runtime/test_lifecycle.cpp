// Start, run and stop: failure policies, the tree driving a run, configure refusals, and a
// real `vita run` process stopped by SIGINT without losing acknowledged messages.
#include "runtime/endpoints.hpp"
#include "runtime_helpers.hpp"

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <chrono>
#include <csignal>
#include <map>
#include <thread>

using namespace vita_test;
using vita::core::RunOutcome;

TEST_CASE("a node that throws at run time fails the pipeline under on_failure = stop", "[runtime][failure]") {
  TempDir dir;
  const auto file = dir.write("p.toml", pipeline_header("fail", "inproc", "on_failure = \"stop\"") + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 200.0, throw_after = 5 }

[[node]]
id = "sink"
plugin = "test.sink"
inputs = { in = "src/out" }
)");
  auto runtime = make_runtime(file);
  runtime->start();
  CHECK(runtime->wait() == RunOutcome::node_failed);
  CHECK_THAT(runtime->stop_reason(), Catch::Contains("src") && Catch::Contains("counter told to fail"));
  CHECK(vita::core::exit_code(RunOutcome::node_failed) == 4);
  bool src_failed = false;
  for (const auto& s : runtime->node_states())
    if (s.id == "src") src_failed = s.failed;
  CHECK(src_failed);
  // The sink got the four messages published before the failure.
  CHECK(runtime->input_stats()[0].received == 4);
}

TEST_CASE("on_failure = continue keeps the other nodes running", "[runtime][failure]") {
  TempDir dir;
  const auto bodies = dir / "b.jsonl";
  const auto file = dir.write("p.toml", pipeline_header("continue", "inproc", "on_failure = \"continue\"") + R"(
[[node]]
id = "broken"
plugin = "test.counter"
params = { rate_hz = 500.0, throw_after = 2 }

[[node]]
id = "echo"
plugin = "test.echo"

[[node]]
id = "caller"
plugin = "test.caller"
params = { rate_hz = 50.0, count = 10 }
calls = { target = "echo/echo" }

[[node]]
id = "sink"
plugin = "test.sink"
params = { body_file = ")" + bodies.string() +
                                            R"(" }
inputs = { in = "caller/results" }
)");
  auto runtime = make_runtime(file);
  runtime->start();
  CHECK(runtime->wait() == RunOutcome::stop_requested);
  CHECK(read_lines(bodies).size() == 10);
  for (const auto& s : runtime->node_states()) CHECK(s.failed == (s.id == "broken"));
}

TEST_CASE("the behaviour tree drives nodes and ends the run", "[runtime][tree]") {
  TempDir dir;
  const auto status_log = dir / "status.jsonl";
  const auto bodies = dir / "b.jsonl";
  const auto file = dir.write("p.toml", pipeline_header("tree", "inproc", "tick_hz = 50") + R"(
[blackboard]
word = "hello"

[[node]]
id = "echo"
plugin = "test.echo"

[[node]]
id = "sink"
plugin = "test.sink"
params = { body_file = ")" + bodies.string() +
                                            R"(" }
inputs = { in = "tree/out" }

[[node]]
id = "monitor"
plugin = "test.sink"
params = { body_file = ")" + status_log.string() +
                                            R"(" }
inputs = { in = { from = "tree/status", queue = 1000 } }

[tree]
root = "main"
[tree.nodes.main]
type = "Sequence"
children = ["ask", "tell"]

[tree.nodes.ask]
type = "CallService"
service = "echo/echo"
body = { fields = { word = "{word}" } }
store = "answer"

[tree.nodes.tell]
type = "Publish"
topic = "out"
message = "record"
body = { fields = { said = "{answer}" } }
)");
  auto runtime = make_runtime(file);
  runtime->start();
  CHECK(runtime->wait() == RunOutcome::tree_success);
  const auto published = read_lines(bodies);
  REQUIRE(published.size() == 1);
  const auto body = nlohmann::json::parse(published[0]);
  CHECK(body["fields"]["said"]["fields"]["word"] == "hello");
  CHECK(body["fields"]["said"]["fields"]["echoed_by"] == "echo");
  // Every status change was published; the root went RUNNING, then SUCCESS (then IDLE when
  // the stopping runtime halts the tree).
  std::vector<std::string> root_changes;
  for (const auto& line : read_lines(status_log)) {
    const auto change = nlohmann::json::parse(line)["fields"];
    if (change["node"] == "main") root_changes.push_back(change["to"].get<std::string>());
  }
  REQUIRE(root_changes.size() >= 2);
  CHECK(root_changes[0] == "RUNNING");
  CHECK(std::find(root_changes.begin() + 1, root_changes.end(), "SUCCESS") != root_changes.end());
}

TEST_CASE("a plugin whose configure throws is refused with its file and reason", "[runtime][loader]") {
  TempDir dir;
  const auto file = dir.write("p.toml", pipeline_header("cfg") + R"(
[[node]]
id = "src"
plugin = "test.counter"

[[node]]
id = "bad"
plugin = "test.sink"
params = { log_file = "/nonexistent-dir/x.log" }
inputs = { in = "src/out" }
)");
  auto runtime = make_runtime(file);
  try {
    runtime->start();
    FAIL("start() should have thrown");
  } catch (const vita::core::Error& e) {
    const std::string what = e.what();
    CHECK_THAT(what, Catch::Contains("node 'bad'"));
    CHECK_THAT(what, Catch::Contains("vita-test.sink.so"));
    CHECK_THAT(what, Catch::Contains("log_file"));
    CHECK_THAT(what, Catch::Contains("cannot write /nonexistent-dir/x.log"));
  }
}

namespace {
// `vita run FILE`; with `runtime_dir`, $XDG_RUNTIME_DIR (where ipc directories go) set to it.
pid_t spawn_vita_run(const fs::path& file, const fs::path& runtime_dir = {}) {
  const pid_t child = fork();
  if (child == 0) {
    if (!runtime_dir.empty()) ::setenv("XDG_RUNTIME_DIR", runtime_dir.c_str(), 1);
    ::unsetenv("VITA_PLUGIN_PATH");
    execl(VITA_EXE, VITA_EXE, "run", file.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return child;
}
}  // namespace

TEST_CASE("SIGINT or SIGTERM stops `vita run` cleanly and nothing acknowledged is lost", "[runtime][shutdown]") {
  const std::string transport = GENERATE(as<std::string>{}, "inproc", "tcp");
  const int signal_number = GENERATE(SIGINT, SIGTERM);
  TempDir dir;
  const auto ack = dir / "ack.log";
  const auto log = dir / "sink.log";
  const auto file = dir.write("p.toml", pipeline_header("sigint", transport) + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 1000.0, burst = 5, ack_file = ")" +
                                            ack.string() + R"(" }

[[node]]
id = "sink"
plugin = "test.sink"
params = { delay_ms = 1, log_file = ")" + log.string() +
                                            R"(" }
inputs = { in = { from = "src/out", queue = 100000 } }
)");
  const pid_t child = spawn_vita_run(file);
  REQUIRE(child > 0);
  // Wait until messages flow, then interrupt.
  for (int i = 0; i < 200 && read_lines(ack).size() < 200; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ::kill(child, signal_number);
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);

  const auto acked = read_lines(ack);
  bool stopped = false;
  const auto got = read_sink(log, &stopped);
  INFO("transport " << transport << ", signal " << signal_number);
  REQUIRE(acked.size() >= 200);
  CHECK(stopped);
  REQUIRE(got.size() == acked.size());
  for (std::size_t i = 0; i < got.size(); ++i) CHECK(got[i].n == std::stoll(acked[i]));
}

TEST_CASE("a node that does not stop within stop_deadline_ms is abandoned and the exit code says so",
          "[runtime][shutdown]") {
  TempDir dir;
  const auto log = dir / "sink.log";
  const auto file = dir.write("p.toml", pipeline_header("hang", "inproc", "stop_deadline_ms = 300") + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 100.0 }

[[node]]
id = "sink"
plugin = "test.sink"
params = { stop_delay_ms = 20000, log_file = ")" +
                                            log.string() + R"(" }
inputs = { in = "src/out" }
)");
  const pid_t child = spawn_vita_run(file);
  REQUIRE(child > 0);
  for (int i = 0; i < 200 && read_lines(log).size() < 5; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const auto asked = std::chrono::steady_clock::now();
  ::kill(child, SIGTERM);
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 4);
  // Far less than the 20 s the node would take; the deadline is what ended it.
  CHECK(std::chrono::steady_clock::now() - asked < std::chrono::seconds(15));
}

TEST_CASE("a node that hangs at stop does not use up the stop deadline of the nodes stopped after it",
          "[runtime][shutdown]") {
  // "slow" needs 300 ms of its 1000 ms deadline and must not be abandoned for "hung"'s hang,
  // whichever of the two is asked to stop first (both file orders).
  const std::string slow =
      "[[node]]\nid = \"slow\"\nplugin = \"test.sink\"\nparams = { stop_delay_ms = 300 }\n"
      "inputs = { in = \"src/out\" }\n\n";
  const std::string hung =
      "[[node]]\nid = \"hung\"\nplugin = \"test.sink\"\nparams = { stop_delay_ms = 3000 }\n"
      "inputs = { in = \"src/out\" }\n\n";
  for (const bool hung_last : {true, false}) {
    INFO("hung is " << (hung_last ? "after" : "before") << " slow in the file");
    TempDir dir;
    const auto file = dir.write("p.toml", pipeline_header("two", "inproc", "stop_deadline_ms = 1000") +
                                              "[[node]]\nid = \"src\"\nplugin = \"test.counter\"\n"
                                              "params = { rate_hz = 100.0 }\n\n" +
                                              (hung_last ? slow + hung : hung + slow));
    auto runtime = make_runtime(file);
    runtime->start();
    runtime->request_stop("test over");
    CHECK(runtime->wait() == RunOutcome::stop_requested);
    std::map<std::string, vita::core::NodeState> states;
    for (const auto& s : runtime->node_states()) states[s.id] = s;
    REQUIRE(states.size() == 3);
    CHECK_THAT(states["hung"].error, Catch::Contains("abandoned"));
    INFO(states["slow"].error);
    CHECK_FALSE(states["slow"].failed);
    CHECK_FALSE(states["src"].failed);
  }
}

TEST_CASE("a running tree ticks again when a reply arrives instead of waiting for the next period", "[runtime][tree]") {
  TempDir dir;
  // At 1 Hz, three calls in a row would need four periodic ticks without wake-up ticks.
  const auto file = dir.write("p.toml", pipeline_header("wake", "inproc", "tick_hz = 1") + R"(
[[node]]
id = "echo"
plugin = "test.echo"

[tree]
root = "main"
[tree.nodes.main]
type = "Sequence"
children = [
  { type = "CallService", service = "echo/echo", store = "a" },
  { type = "CallService", service = "echo/echo", store = "b" },
  { type = "CallService", service = "echo/echo", store = "c" },
]
)");
  auto runtime = make_runtime(file);
  runtime->start();
  CHECK(runtime->wait() == RunOutcome::tree_success);
  CHECK(runtime->tick_lateness_us().size() == 1);  // only the first tick came from the 1 Hz grid
}

TEST_CASE("messages queued for the tree between ticks do not keep its thread busy", "[runtime][tree]") {
  // The tree takes a message only when a leaf asks for it; until then it sits in the tree's
  // queue, and the tree thread must still sleep between ticks rather than spin on it. CPU
  // time, not wall time: an idle pipeline uses almost none however busy the machine is.
  TempDir dir;
  const auto file = dir.write("p.toml", pipeline_header("queued", "inproc", "tick_hz = 5") + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 50.0, count = 5 }

[tree]
root = "main"
[tree.nodes.main]
type = "Sequence"
children = [
  { type = "Wait", ms = 1500 },
  { type = "WaitMessage", topic = "src/out" },
]
)");
  auto runtime = make_runtime(file);
  auto cpu_seconds = [] {
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    return static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
           static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec) / 1e6;
  };
  const double cpu_before = cpu_seconds();
  const auto wall_before = std::chrono::steady_clock::now();
  runtime->start();
  CHECK(runtime->wait() == RunOutcome::tree_success);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_before).count();
  const double cpu = cpu_seconds() - cpu_before;
  INFO("cpu " << cpu << " s over " << wall << " s");
  REQUIRE(wall >= 1.4);     // the Wait ran its course while the messages were queued
  CHECK(cpu < 0.1 * wall);  // spinning took 0.55 s of 1.8 s on a saturated machine, idling 0.005
}

namespace {
// The ipc directory of the run with process id `pid`, once it holds sockets (empty if it
// does not within ~10 s).
fs::path ipc_dir_of(const fs::path& runtime_dir, pid_t pid) {
  const std::string prefix = "vita-" + std::to_string(pid) + "-";
  for (int i = 0; i < 500; ++i) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(runtime_dir, ec))
      if (e.path().filename().string().rfind(prefix, 0) == 0 && !fs::is_empty(e.path(), ec)) return e.path();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return {};
}
}  // namespace

TEST_CASE("an ipc run removes the socket directory a killed run left, and leaves a live run's alone",
          "[runtime][shutdown][ipc]") {
  TempDir dir;
  const fs::path runtime_dir = dir.path() / "run";
  fs::create_directories(runtime_dir);
  const auto endless = dir.write("endless.toml", pipeline_header("endless", "ipc") + R"(
[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 100.0 }

[[node]]
id = "sink"
plugin = "test.sink"
inputs = { in = "src/out" }
)");
  const pid_t killed = spawn_vita_run(endless, runtime_dir);
  REQUIRE(killed > 0);
  const fs::path stale = ipc_dir_of(runtime_dir, killed);
  REQUIRE(!stale.empty());
  ::kill(killed, SIGKILL);
  int status = 0;
  REQUIRE(::waitpid(killed, &status, 0) == killed);
  REQUIRE(WIFSIGNALED(status));
  REQUIRE(fs::exists(stale));  // nothing ran to remove it

  const pid_t live = spawn_vita_run(endless, runtime_dir);
  REQUIRE(live > 0);
  const fs::path live_dir = ipc_dir_of(runtime_dir, live);
  REQUIRE(!live_dir.empty());

  // A run that ends by itself: its tree calls a service once.
  const auto once = dir.write("once.toml", pipeline_header("once", "ipc") + R"(
[[node]]
id = "echo"
plugin = "test.echo"

[tree]
root = "main"
[tree.nodes.main]
type = "CallService"
service = "echo/echo"
)");
  const pid_t next = spawn_vita_run(once, runtime_dir);
  REQUIRE(next > 0);
  REQUIRE(::waitpid(next, &status, 0) == next);
  CHECK((WIFEXITED(status) && WEXITSTATUS(status) == 0));
  CHECK_FALSE(fs::exists(stale));
  CHECK(fs::exists(live_dir));

  ::kill(live, SIGTERM);
  REQUIRE(::waitpid(live, &status, 0) == live);
  CHECK((WIFEXITED(status) && WEXITSTATUS(status) == 0));
  CHECK_FALSE(fs::exists(live_dir));  // the live run still removes its own at the end
}

TEST_CASE("an ipc run never uses a socket directory someone prepared under its name", "[runtime][ipc][security]") {
  TempDir dir;
  const fs::path base = dir.path() / "run";
  const fs::path elsewhere = dir.path() / "elsewhere";
  fs::create_directories(base);
  fs::create_directories(elsewhere);
  struct RuntimeDir {
    explicit RuntimeDir(const fs::path& p) { ::setenv("XDG_RUNTIME_DIR", p.c_str(), 1); }
    ~RuntimeDir() { ::unsetenv("XDG_RUNTIME_DIR"); }
  } runtime_dir(base);
  zmq::context_t context;
  // The name of the directory one run takes tells the next names: vita-<pid>-<n>, n counting up.
  std::string first_dir;
  {
    vita::core::rt::Endpoints probe(vita::core::Transport::ipc, "");
    zmq::socket_t s(context, zmq::socket_type::pull);
    s.set(zmq::sockopt::linger, 0);
    const std::string address = probe.bind(s, "probe", "in");
    first_dir = fs::path(address.substr(std::string("ipc://").size())).parent_path().filename().string();
  }
  const auto dash = first_dir.rfind('-');
  REQUIRE(dash != std::string::npos);
  const std::string prefix = first_dir.substr(0, dash + 1);
  const int n = std::stoi(first_dir.substr(dash + 1));
  // The next names, prepared by another: symlinks to a directory of theirs, and one plain one.
  for (int k = 1; k <= 5; ++k) fs::create_directory_symlink(elsewhere, base / (prefix + std::to_string(n + k)));
  fs::create_directories(base / (prefix + std::to_string(n + 6)));

  vita::core::rt::Endpoints endpoints(vita::core::Transport::ipc, "");
  zmq::socket_t s(context, zmq::socket_type::pull);
  s.set(zmq::sockopt::linger, 0);
  const std::string address = endpoints.bind(s, "node", "in");
  const fs::path used = fs::path(address.substr(std::string("ipc://").size())).parent_path();
  INFO(used.string());
  CHECK(fs::is_directory(fs::symlink_status(used)));
  const int taken = std::stoi(used.filename().string().substr(dash + 1));
  CHECK(taken > n + 6);
  CHECK((fs::status(used).permissions() & fs::perms::all) == fs::perms::owner_all);
  CHECK(fs::is_empty(elsewhere));
}
