// A real ROS 1 master on loopback (roscore on a port of its own) and the rospy fake QTrobot
// (tests/robots/peers/fake_qtrobot.py), for the tests of tests/ros/ and vita_bench's ros
// section. A peer that does not come up throws, with its output.
#pragma once

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace ros_test {

namespace fs = std::filesystem;
using nlohmann::json;

// A port no one listens on now (the kernel's choice of a free one).
inline int free_port() {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &n);
  ::close(s);
  return ntohs(a.sin_port);
}

inline bool port_open(int port) {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  const bool open = ::connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  ::close(s);
  return open;
}

// A program in a process group of its own (roscore's children go with it), output to `log`.
class Child {
 public:
  Child() = default;
  Child(const std::vector<std::string>& argv, const fs::path& log) {
    pid_ = ::fork();
    if (pid_ == 0) {
      ::setpgid(0, 0);
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      std::vector<char*> args;
      for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      ::execvp(args[0], args.data());
      ::_exit(127);
    }
    ::setpgid(pid_, pid_);
  }
  Child(Child&& o) noexcept : pid_(o.pid_) { o.pid_ = -1; }
  Child& operator=(Child&& o) noexcept {
    stop();
    pid_ = o.pid_;
    o.pid_ = -1;
    return *this;
  }
  ~Child() { stop(); }
  pid_t pid() const { return pid_; }
  // Waits at most `limit` for the program to end; its exit code, or -1 (killed, or still running
  // at the limit: then it is stopped).
  int wait(std::chrono::seconds limit) {
    const auto deadline = std::chrono::steady_clock::now() + limit;
    int status = 0;
    while (std::chrono::steady_clock::now() < deadline) {
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    stop(SIGKILL);
    return -1;
  }
  // Ends the program and its group: SIGINT as a user stopping roscore would (it ends rosmaster
  // and rosout), then SIGKILL for what is left. With SIGKILL, the program's children go first:
  // roslaunch starts rosmaster and rosout in sessions of their own, out of the group's reach.
  void stop(int sig = SIGINT) {
    if (pid_ <= 0) return;
    if (sig == SIGKILL)
      for (const pid_t child : children_of(pid_)) ::kill(child, SIGKILL);
    ::kill(-pid_, sig);
    for (int i = 0; i < 100; ++i) {
      if (::waitpid(pid_, nullptr, WNOHANG) == pid_) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ::kill(-pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

 private:
  static std::vector<pid_t> children_of(pid_t parent) {
    std::vector<pid_t> out;
    for (const auto& e : fs::directory_iterator("/proc")) {
      const std::string name = e.path().filename().string();
      if (name.find_first_not_of("0123456789") != std::string::npos) continue;
      std::ifstream stat(e.path() / "stat");
      std::string line;
      std::getline(stat, line);
      const auto close = line.rfind(')');
      if (close == std::string::npos) continue;
      std::istringstream rest(line.substr(close + 2));
      char state = 0;
      pid_t ppid = 0;
      rest >> state >> ppid;
      if (ppid == parent) out.push_back(static_cast<pid_t>(std::stoi(name)));
    }
    return out;
  }

  pid_t pid_ = -1;
};

// The environment every ROS program of a test gets: its master, and loopback for addresses.
inline void set_ros_env(int port) {
  const std::string uri = "http://127.0.0.1:" + std::to_string(port);
  ::setenv("ROS_MASTER_URI", uri.c_str(), 1);
  ::setenv("ROS_IP", "127.0.0.1", 1);
  ::unsetenv("ROS_HOSTNAME");
  // roslaunch writes logs under ROS_HOME; keep them out of the user's home.
}

inline Child start_roscore(int port, const fs::path& dir) {
  ::setenv("ROS_HOME", (dir / "ros_home").c_str(), 1);
  set_ros_env(port);
  // roscore is a Python program; Debian's modules are /usr/bin/python3's.
  Child core({"/usr/bin/python3", "/usr/bin/roscore", "-p", std::to_string(port)}, dir / "roscore.log");
  for (int i = 0; i < 600 && !port_open(port); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  if (!port_open(port))
    throw std::runtime_error(
        "roscore -p " + std::to_string(port) + " did not start: " +
        vita::test::run_command("cat " + vita::test::shell_quote((dir / "roscore.log").string())).out);
  return core;
}

inline fs::path fake_qtrobot_script(const fs::path& source_dir) {
  return source_dir / "tests" / "robots" / "peers" / "fake_qtrobot.py";
}

// Starts the fake robot and waits for its port file (it is registered and serving then).
inline Child start_fake(const fs::path& source_dir, const fs::path& dir, const std::vector<std::string>& options,
                        const std::string& name = "fake") {
  const fs::path port_file = dir / (name + ".port");
  fs::remove(port_file);
  std::vector<std::string> argv = {"/usr/bin/python3",
                                   fake_qtrobot_script(source_dir).string(),
                                   "--port-file",
                                   port_file.string(),
                                   "--log",
                                   (dir / (name + ".jsonl")).string()};
  argv.insert(argv.end(), options.begin(), options.end());
  Child fake(argv, dir / (name + ".out"));
  for (int i = 0; i < 600 && !fs::exists(port_file); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  if (!fs::exists(port_file))
    throw std::runtime_error(
        "the fake QTrobot did not start: " +
        vita::test::run_command("cat " + vita::test::shell_quote((dir / (name + ".out")).string())).out);
  return fake;
}

inline std::vector<json> json_lines(const fs::path& file) {
  std::vector<json> out;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(json::parse(line));
  return out;
}

}  // namespace ros_test
