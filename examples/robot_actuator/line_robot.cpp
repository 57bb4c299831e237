// example.line_robot: a robot actuator written out of tree against the installed VITA SDK.
//
// The robot here is anything that speaks a small line protocol over TCP: for each line of
// the session, VITA sends one JSON object on one line,
//
//   {"id": 3, "say": "How was your week?", "emotion": "interested", "gesture": "lean_forward"}
//
// (emotion and gesture already mapped to the robot's own names by the robot file), and the
// robot answers with {"done": 3} once it has said the line, or {"id": 3, "error": "..."} when
// it cannot. The node then reports `spoken` ({text, kind}, plus `error`), as every robot
// does (docs/robots.md). fake_robot.py beside this file plays such a robot.
//
// The exchange blocks the node's own thread while the robot speaks, which is what a robot
// node is for; it polls ctx.stopping() so that Ctrl-C or the session's end never waits for
// the robot (docs/writing-a-plugin.md, "A call that blocks").
#include <vita/vita.hpp>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <map>
#include <set>
#include <string>

#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

class LineRobot final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("example.line_robot", vita::Kind::actuator,
                     "A robot that speaks a JSON line protocol over TCP: says each utterance, reports it spoken");
    c.version = "0.1.0";
    c.input("utterance", "utterance", "Lines for the robot to say (tree/say)");
    c.output("spoken", "event", "label \"spoken\" once the robot has said a line: data {text, kind}, and error");
    c.param("host", vita::ParamType::string, "The robot's address").def("127.0.0.1");
    c.param("port", vita::ParamType::integer, "The robot's TCP port").range(1, 65535);
    c.param("timeout_ms", vita::ParamType::integer, "How long the robot may take to connect and to say one line")
        .def(30000)
        .range(100, 600000);
    c.param("emotions", vita::ParamType::table, "VITA's emotion -> the robot's name for it; {} sends VITA's own")
        .def(json::object());
    c.param("gestures", vita::ParamType::table, "VITA's gesture -> the robot's name for it; {} sends VITA's own")
        .def(json::object());
    c.param("on_error", vita::ParamType::string,
            "A line the robot could not say: fail (the session ends as robot_failed) or skip (logged, the session "
            "goes on)")
        .def("fail")
        .one_of({"fail", "skip"});
    return c;
  }

  void configure(const vita::Params& p) override {
    host_ = p.get<std::string>("host");
    port_ = std::to_string(p.get<int>("port"));
    timeout_ = std::chrono::milliseconds(p.get<int>("timeout_ms"));
    skip_errors_ = p.get<std::string>("on_error") == "skip";
    emotions_ = names(p, "emotions");
    gestures_ = names(p, "gestures");
  }

  void start(vita::Context& ctx) override {
    ctx.log().info("robot at {}:{}; {} emotion and {} gesture name(s) mapped", host_, port_, emotions_.size(),
                   gestures_.size());
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto u = vita::msg::Utterance::from_message(in.message);
    const json request = {{"id", ++line_},
                          {"say", u.text},
                          {"emotion", mapped(ctx, emotions_, "emotion", u.emotion)},
                          {"gesture", mapped(ctx, gestures_, "gesture", u.gesture)}};
    std::string error = say(ctx, request.dump() + "\n");
    if (!error.empty()) {
      close_connection();  // a half-finished exchange: the next line starts afresh
      ctx.log().error("line {} not said: {}", line_, error);
      if (skip_errors_) error.clear();
    }
    vita::msg::Event done;
    done.label = "spoken";
    // `kind` (greeting, follow_up, closing...) tells a listener such as a simulated coachee
    // whether the robot asked something.
    done.data = {{"text", u.text}, {"kind", u.meta.is_object() ? u.meta.value("kind", std::string()) : std::string()}};
    if (!error.empty()) done.data["error"] = error;
    ctx.publish("spoken", done.to_message());
  }

  void stop(vita::Context&) override { close_connection(); }

  ~LineRobot() override { close_connection(); }

 private:
  // A name map from the robot file: every value a string.
  static std::map<std::string, std::string> names(const vita::Params& p, const std::string& key) {
    std::map<std::string, std::string> out;
    for (const auto& [from, to] : p.raw().at(key).items()) {
      if (!to.is_string())
        throw vita::ConfigError(key, key + "." + from + ": expected the robot's name (a string), got " + to.dump());
      out[from] = to.get<std::string>();
    }
    return out;
  }

  // VITA's word in the robot's names. An empty map passes VITA's words on; a word the map
  // does not have is sent as none, with one warning per word, so a missing entry shows.
  std::string mapped(vita::Context& ctx, const std::map<std::string, std::string>& map, const std::string& what,
                     const std::string& word) {
    if (map.empty() || word.empty()) return word;
    if (auto it = map.find(word); it != map.end()) return it->second;
    if (warned_.insert(what + ":" + word).second)
      ctx.log().warn("{} \"{}\" is not in the robot file's {}s map; sending none", what, word, what);
    return "";
  }

  // Sends one line and waits for its answer; "" when the robot said it, else why not.
  std::string say(vita::Context& ctx, const std::string& line) {
    const auto deadline = Clock::now() + timeout_;
    if (fd_ < 0) {
      if (std::string error = connect_robot(ctx, deadline); !error.empty()) return error;
    }
    for (std::size_t sent = 0; sent < line.size();) {
      const ssize_t n = ::send(fd_, line.data() + sent, line.size() - sent, MSG_NOSIGNAL);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return "sending to the robot at " + where() + ": " + std::strerror(errno);
      sent += static_cast<std::size_t>(n);
    }
    while (true) {
      const auto newline = buffer_.find('\n');
      if (newline == std::string::npos) {
        if (std::string error = read_more(ctx, deadline); !error.empty()) return error;
        continue;
      }
      const json answer = json::parse(buffer_.substr(0, newline), nullptr, false);
      buffer_.erase(0, newline + 1);
      if (!answer.is_object()) return "the robot at " + where() + " answered with something that is not JSON";
      if (answer.contains("error") && is_line(answer, "id")) {
        const json& e = answer["error"];
        return "the robot at " + where() +
               " could not say the line: " + (e.is_string() ? e.get<std::string>() : e.dump());
      }
      if (is_line(answer, "done")) return "";
      // An answer to an earlier line that timed out: not this one's.
    }
  }

  // Whether answer[key] is the number of the line being said.
  bool is_line(const json& answer, const char* key) const {
    const auto it = answer.find(key);
    return it != answer.end() && it->is_number_integer() && it->get<long>() == line_;
  }

  std::string connect_robot(vita::Context& ctx, Clock::time_point deadline) {
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* found = nullptr;
    if (const int rc = ::getaddrinfo(host_.c_str(), port_.c_str(), &hints, &found); rc != 0)
      return "cannot resolve the robot's host " + host_ + ": " + ::gai_strerror(rc);
    std::string error = "no address for " + host_;
    for (addrinfo* a = found; a && fd_ < 0; a = a->ai_next) {
      const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
      if (fd < 0) continue;
      if (::connect(fd, a->ai_addr, a->ai_addrlen) == 0 || errno == EINPROGRESS) {
        // Connected when the socket turns writable without a pending error.
        pollfd pfd{fd, POLLOUT, 0};
        while (!ctx.stopping() && Clock::now() < deadline && ::poll(&pfd, 1, kPollMs) == 0) {
        }
        int so_error = ETIMEDOUT;
        socklen_t len = sizeof so_error;
        if (pfd.revents) ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &so_error, &len);
        if (pfd.revents && so_error == 0) {
          fd_ = fd;
          break;
        }
        error = std::strerror(so_error);
      } else {
        error = std::strerror(errno);
      }
      ::close(fd);
    }
    ::freeaddrinfo(found);
    if (fd_ < 0) return "cannot reach the robot at " + where() + ": " + (ctx.stopping() ? "stopping" : error);
    return "";
  }

  std::string read_more(vita::Context& ctx, Clock::time_point deadline) {
    char chunk[4096];
    while (true) {
      if (ctx.stopping()) return "the pipeline stopped before the robot at " + where() + " had said the line";
      if (Clock::now() >= deadline)
        return "the robot at " + where() + " did not answer within " + std::to_string(timeout_.count()) + " ms";
      pollfd pfd{fd_, POLLIN, 0};
      if (::poll(&pfd, 1, kPollMs) <= 0) continue;
      const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
      if (n > 0) {
        buffer_.append(chunk, static_cast<std::size_t>(n));
        return "";
      }
      if (n < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      return "the robot at " + where() + " closed the connection" +
             (n < 0 ? std::string(": ") + std::strerror(errno) : std::string());
    }
  }

  void close_connection() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
    buffer_.clear();
  }

  std::string where() const { return host_ + ":" + port_; }

  // How often a wait looks at ctx.stopping().
  static constexpr int kPollMs = 50;

  std::string host_, port_;
  std::chrono::milliseconds timeout_{30000};
  bool skip_errors_ = false;
  std::map<std::string, std::string> emotions_, gestures_;
  std::set<std::string> warned_;
  int fd_ = -1;
  std::string buffer_;  // what the robot sent after the last answer read
  long line_ = 0;
};

}  // namespace

VITA_PLUGIN(LineRobot)
