// Context::stop_token() from the host: a node blocked in a call of its own (test.polling_robot,
// standing in for an HTTP request to a robot) learns at SIGINT that the pipeline stops and
// returns, so `vita run` ends cleanly instead of abandoning it at the stop deadline (exit 4,
// as tests/runtime/test_lifecycle.cpp's abandoned node shows).
#include "runtime_helpers.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <csignal>
#include <thread>

using namespace vita_test;

namespace {

// `vita run FILE` with its output in `out`.
pid_t spawn_vita_run(const fs::path& file, const fs::path& out) {
  const pid_t child = fork();
  if (child == 0) {
    const int fd = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::unsetenv("VITA_PLUGIN_PATH");
    execl(VITA_EXE, VITA_EXE, "run", file.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  return child;
}

std::string read_all(const fs::path& file) {
  std::ifstream in(file);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST_CASE("a node blocked in a call polling ctx.stopping() ends cleanly at SIGINT instead of being abandoned",
          "[runtime][shutdown][stop_token]") {
  const std::string in = GENERATE(as<std::string>{}, "message", "timer");
  TempDir dir;
  const auto calls = dir / "calls.log";
  // The call would last 10 minutes, the deadline is 60 s: only the stop token ends it in time.
  std::string file_text = pipeline_header("stop token", "inproc", "stop_deadline_ms = 60000") + R"(
[[node]]
id = "robot"
plugin = "test.polling_robot"
params = { in = ")" + in + R"(", log_file = ")" +
                          calls.string() + R"(" }
)";
  if (in == "message")
    file_text += R"(inputs = { command = "src/out" }

[[node]]
id = "src"
plugin = "test.counter"
params = { rate_hz = 20.0, count = 3 }
)";
  const auto file = dir.write("p.toml", file_text);
  const pid_t child = spawn_vita_run(file, dir / "out.txt");
  REQUIRE(child > 0);
  // Interrupt once the robot is inside its call.
  for (int i = 0; i < 1000 && read_lines(calls).empty(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  REQUIRE(read_lines(calls) == std::vector<std::string>{"calling 1"});
  ::kill(child, SIGINT);
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  const std::string out = read_all(dir / "out.txt");
  INFO(out);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  CHECK(out.find("abandoned") == std::string::npos);
  const auto lines = read_lines(calls);
  REQUIRE(lines.size() >= 2);
  CHECK(lines[0] == "calling 1");
  CHECK(lines[1] == "ended 1: pipeline stopping");
  // Inputs still queued at the stop are delivered, and each call made then returns at once.
  for (std::size_t i = 2; i < lines.size(); ++i)
    CHECK(lines[i].find(i % 2 == 0 ? "calling" : ": pipeline stopping") != std::string::npos);
}
