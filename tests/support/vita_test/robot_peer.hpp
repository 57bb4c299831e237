// A fake robot for tests and benchmarks: one of tests/support/peers/ (fake_misty.py,
// fake_furhat.py) started as its own process by the contract every fake peer follows,
// `PROGRAM --port-file FILE --log FILE [options]`, ready when the constructor returns, killed
// by the destructor, and read back through its log of calls (one JSON object per line).
#pragma once

#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

namespace vita::test {

// Debian's python3, not whatever python3 comes first on PATH.
inline const char* kPython = "/usr/bin/python3";

// A fake robot for one test: started in the constructor, ready (its port written) when it
// returns, killed in the destructor.
class RobotPeer {
 public:
  // `script`: one of tests/support/peers/*.py.
  explicit RobotPeer(const std::filesystem::path& script, const std::vector<std::string>& options = {}) {
    port_file_ = dir_ / "port";
    log_ = dir_ / "calls.jsonl";
    std::vector<std::string> argv = {kPython, script.string(), "--port-file", port_file_.string(),
                                     "--log", log_.string()};
    argv.insert(argv.end(), options.begin(), options.end());
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      // Dies with the test, even one that crashed: an orphan would keep the test's stdout
      // open (and a pipe reading it waiting) for ever.
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      std::vector<char*> args;
      for (auto& a : argv) args.push_back(a.data());
      args.push_back(nullptr);
      ::execv(args[0], args.data());
      ::_exit(127);
    }
    // Python starts in well under a second; 30 s covers a machine busy with a build.
    for (int i = 0; i < 3000 && !std::filesystem::exists(port_file_); ++i) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        throw std::runtime_error(script.string() + " exited before it was ready");
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::ifstream in(port_file_);
    if (!(in >> port_)) throw std::runtime_error(script.string() + " wrote no port to " + port_file_.string());
  }
  ~RobotPeer() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  RobotPeer(const RobotPeer&) = delete;
  RobotPeer& operator=(const RobotPeer&) = delete;

  int port() const { return port_; }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }

  // Every line of the log so far: HTTP calls ({method, path, query, body, problems, status,
  // t, ...}) and, for Misty, WebSocket records ({ws: open|message|event|closed, ...}).
  std::vector<nlohmann::json> log() const {
    std::vector<nlohmann::json> out;
    std::ifstream in(log_);
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) out.push_back(nlohmann::json::parse(line));
    return out;
  }
  // The HTTP calls alone, in the order the robot received them.
  std::vector<nlohmann::json> calls() const {
    std::vector<nlohmann::json> out;
    for (auto& r : log())
      if (r.contains("method")) out.push_back(r);
    return out;
  }
  // Waits (bounded) until the log has a record satisfying `pred`, for what the robot sends
  // after the node's call returned (Misty's completion event is logged after it is sent).
  template <typename Pred>
  bool wait_for(Pred pred, std::chrono::seconds limit = std::chrono::seconds(10)) const {
    const auto until = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < until) {
      for (const auto& r : log())
        if (pred(r)) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }

 private:
  vita::test::TempDir dir_;
  std::filesystem::path port_file_, log_;
  pid_t pid_ = -1;
  int port_ = 0;
};

}  // namespace vita::test
