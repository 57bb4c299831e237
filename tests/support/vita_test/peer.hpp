// A fake peer: a program that plays a robot's side of its protocol in a test, started as
// docs/robots.md's contract says: `PROGRAM [options] --port-file FILE`. It is ready when
// FILE holds its port (or URI), it logs each call it gets as one JSON line on stdout, and it
// serves until it is killed, which the destructor does (its whole process group, so a peer
// that started a roscore of its own takes it along).
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

namespace vita::test {

class Peer {
 public:
  // Starts `argv` (argv[0] looked up on PATH) with `--port-file <dir>/port` in `dir`, and waits
  // until it is ready; throws, naming the program, when it exits first or is not ready
  // within `ready_within`.
  Peer(const std::vector<std::string>& argv, const std::filesystem::path& dir,
       std::chrono::milliseconds ready_within = std::chrono::seconds(30))
      : command_(describe(argv)), port_file_(dir / "port"), out_(dir / "peer.out"), err_(dir / "peer.err") {
    if (argv.empty()) throw std::invalid_argument("a fake peer needs a program");
    std::filesystem::remove(port_file_);
    std::vector<std::string> args = argv;
    args.insert(args.end(), {"--port-file", port_file_.string()});
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed for " + command_);
    if (pid_ == 0) {
      ::setpgid(0, 0);
      const int out = ::open(out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
      const int err = ::open(err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
      const int in = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
      ::dup2(in, 0);
      ::dup2(out, 1);
      ::dup2(err, 2);
      std::vector<char*> raw;
      for (auto& a : args) raw.push_back(a.data());
      raw.push_back(nullptr);
      ::execvp(raw[0], raw.data());
      ::_exit(127);
    }
    ::setpgid(pid_, pid_);  // also here: the child may not have run yet
    wait_ready(ready_within);
  }

  ~Peer() { kill(); }
  Peer(const Peer&) = delete;
  Peer& operator=(const Peer&) = delete;

  // What the peer wrote to its port file: a port, or a URI.
  const std::string& address() const { return address_; }

  // The calls the peer logged so far, one JSON value per line of its stdout.
  std::vector<nlohmann::json> calls() const {
    std::vector<nlohmann::json> out;
    std::ifstream in(out_);
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) out.push_back(nlohmann::json::parse(line, nullptr, false));
    return out;
  }

  void kill() {
    if (pid_ <= 0) return;
    ::kill(-pid_, SIGTERM);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    int status = 0;
    while (::waitpid(pid_, &status, WNOHANG) == 0) {
      if (std::chrono::steady_clock::now() > deadline) {
        ::kill(-pid_, SIGKILL);
        ::waitpid(pid_, &status, 0);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ::kill(-pid_, SIGKILL);  // whatever it started and left behind
    pid_ = -1;
  }

 private:
  static std::string describe(const std::vector<std::string>& argv) {
    std::string s;
    for (const auto& a : argv) s += (s.empty() ? "" : " ") + a;
    return "`" + s + "`";
  }

  static std::string read(const std::filesystem::path& file) {
    std::ifstream in(file);
    return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }

  std::string failure(const std::string& what) const {
    std::string err = read(err_);
    if (err.size() > 2000) err = "..." + err.substr(err.size() - 2000);
    return "fake peer " + command_ + " " + what + " (its port file: " + port_file_.string() + "); its stderr:\n" +
           (err.empty() ? "(empty)" : err);
  }

  // Ready once the port file holds a line that stays the same between two looks: a peer that
  // writes the file in two steps is not read half-way.
  void wait_ready(std::chrono::milliseconds ready_within) {
    const auto deadline = std::chrono::steady_clock::now() + ready_within;
    std::string seen;
    while (true) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        throw std::runtime_error(failure(
            WIFEXITED(status) ? "exited with status " + std::to_string(WEXITSTATUS(status)) + " before it was ready"
                              : "was killed by signal " + std::to_string(WTERMSIG(status)) + " before it was ready"));
      }
      std::string now = read(port_file_);
      while (!now.empty() && (now.back() == '\n' || now.back() == '\r' || now.back() == ' ')) now.pop_back();
      if (!now.empty() && now == seen) {
        address_ = now;
        return;
      }
      seen = now;
      if (std::chrono::steady_clock::now() > deadline) {
        kill();
        std::ostringstream what;
        what << "was not ready within " << ready_within.count() << " ms: it never wrote its port";
        throw std::runtime_error(failure(what.str()));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
  }

  std::string command_;
  std::filesystem::path port_file_, out_, err_;
  pid_t pid_ = -1;
  std::string address_;
};

}  // namespace vita::test
