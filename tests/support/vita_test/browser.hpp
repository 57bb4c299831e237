// Headless chromium for the web face's tests and bench: tests/web_face/driver.mjs (playwright-
// core driving /usr/bin/chromium) in a child process, spoken to one JSON line at a time.
#pragma once

#include <nlohmann/json.hpp>

#include <chrono>
#include <stdexcept>
#include <string>

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

namespace vita::test {

class Browser {
 public:
  // `driver_dir`: tests/web_face, with driver.mjs and its node_modules (npm ci there).
  explicit Browser(const std::string& driver_dir) {
    int to_child[2], from_child[2];
    if (::pipe(to_child) != 0 || ::pipe(from_child) != 0) throw std::runtime_error("pipe failed");
    pid_ = ::fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      ::dup2(to_child[0], 0);
      ::dup2(from_child[1], 1);
      // Nothing else of the test's: an inherited listening socket would keep its port.
      for (int fd = 3; fd < 1024; ++fd) ::close(fd);
      if (::chdir(driver_dir.c_str()) != 0) ::_exit(126);
      ::execlp("node", "node", "driver.mjs", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::close(to_child[0]);
    ::close(from_child[1]);
    in_ = to_child[1];
    out_ = from_child[0];
    const auto hello = read_line(std::chrono::seconds(60));
    const auto j = nlohmann::json::parse(hello, nullptr, false);
    if (j.is_discarded() || !j.value("ok", false))
      throw std::runtime_error("chromium did not start (" + driver_dir +
                               "/driver.mjs; npm ci there, apt-get install chromium): " + hello);
  }
  ~Browser() {
    if (pid_ <= 0) return;
    const std::string quit = "{\"op\":\"quit\"}\n";
    (void)!::write(in_, quit.data(), quit.size());
    ::close(in_);
    // Give it a few seconds to close chromium and remove its profile, then make sure.
    for (int i = 0; i < 100; ++i) {
      if (::waitpid(pid_, nullptr, WNOHANG) == pid_) {
        pid_ = -1;
        break;
      }
      ::usleep(50'000);
    }
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
    ::close(out_);
  }
  Browser(const Browser&) = delete;
  Browser& operator=(const Browser&) = delete;

  // Sends a command and returns its `value`; throws with the driver's error.
  nlohmann::json command(nlohmann::json cmd, std::chrono::milliseconds limit = std::chrono::seconds(60)) {
    cmd["id"] = ++id_;
    const std::string line = cmd.dump() + "\n";
    if (::write(in_, line.data(), line.size()) != static_cast<ssize_t>(line.size()))
      throw std::runtime_error("the browser driver is gone");
    for (;;) {
      const auto reply = nlohmann::json::parse(read_line(limit), nullptr, false);
      if (reply.is_discarded() || reply.value("id", -1) != id_) continue;
      if (!reply.value("ok", false))
        throw std::runtime_error(cmd.value("op", "") + ": " + reply.value("error", std::string("failed")));
      return reply.value("value", nlohmann::json());
    }
  }

  int open(const std::string& url) { return command({{"op", "open"}, {"url", url}}).at("page").get<int>(); }
  nlohmann::json eval(int page, const std::string& expr) {
    return command({{"op", "eval"}, {"page", page}, {"expr", expr}});
  }
  // Waits (in the page, on every animation frame) until `expr` is truthy; returns its value.
  nlohmann::json wait(int page, const std::string& expr, int timeout_ms = 15000) {
    return command({{"op", "wait"}, {"page", page}, {"expr", expr}, {"timeout_ms", timeout_ms}},
                   std::chrono::milliseconds(timeout_ms + 10000));
  }
  void screenshot(int page, const std::string& path) {
    command({{"op", "screenshot"}, {"page", page}, {"path", path}});
  }
  nlohmann::json snapshot(int page) { return eval(page, "window.vitaFace.snapshot()"); }

 private:
  std::string read_line(std::chrono::milliseconds limit) {
    const auto deadline = std::chrono::steady_clock::now() + limit;
    for (;;) {
      if (const auto nl = buffer_.find('\n'); nl != std::string::npos) {
        std::string line = buffer_.substr(0, nl);
        buffer_.erase(0, nl + 1);
        return line;
      }
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
      if (left <= 0) throw std::runtime_error("the browser driver did not answer in time");
      pollfd p{out_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left)) <= 0) continue;
      char buf[65536];
      const auto n = ::read(out_, buf, sizeof buf);
      if (n <= 0) throw std::runtime_error("the browser driver exited: " + buffer_);
      buffer_.append(buf, static_cast<std::size_t>(n));
    }
  }

  pid_t pid_ = -1;
  int in_ = -1, out_ = -1, id_ = 0;
  std::string buffer_;
};

}  // namespace vita::test
