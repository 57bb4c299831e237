// What the tests of actuator.misty and actuator.furhat share: a fake robot
// (vita_test/robot_peer.hpp) and the real plugin's node driven as the node host drives it.
#pragma once

#include <vita_test/plugin_node.hpp>
#include <vita_test/robot_peer.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <vita/core/plugin_registry.hpp>
#include <vita/testing.hpp>
#include <vita/vita.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

namespace http_robots {

namespace fs = std::filesystem;
using nlohmann::json;

// A fake robot of tests/support/peers/, by file name.
struct Peer : vita::test::RobotPeer {
  explicit Peer(const std::string& script, const std::vector<std::string>& options = {})
      : RobotPeer(fs::path(VITA_SOURCE_DIR) / "tests" / "support" / "peers" / script, options) {}
};

// The calls a fake robot has received on `path`, in order.
inline std::vector<json> calls_to(const Peer& peer, const std::string& path) {
  std::vector<json> out;
  for (const auto& c : peer.calls())
    if (c["path"] == path) out.push_back(c);
  return out;
}

// A port nobody listens on: bound, then closed (a connection to it is refused).
inline int closed_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0)
    throw std::runtime_error("no free port");
  ::close(fd);
  return ntohs(a.sin_port);
}

inline double wall_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// One node of a real robot plugin, with a recording context, driven line by line.
struct RobotNode {
  RobotNode(const std::string& plugin, const json& params)
      : registry({VITA_PLUGIN_DIR}),
        node(vita::test::configured_node(registry, plugin, params)),
        ctx(registry.load(plugin)->contract(), "robot") {
    ctx.on_publish = [this](const std::string& port, const vita::Message& m) {
      if (port == "spoken") spoken_at.push_back(wall_s());
      (void)m;
    };
    node->start(ctx);
  }
  ~RobotNode() { node->stop(ctx); }

  // Delivers a line and returns once the node has nothing left to do: a line being said is
  // followed on a timer (so that `control` is heard meanwhile), driven here as the node host
  // drives it, until no timer is left.
  void say(const std::string& text, const std::string& emotion = "", const std::string& gesture = "",
           const std::string& kind = "follow_up") {
    say_async(text, emotion, gesture, kind);
    settle();
  }
  // Delivers a line and returns at once, with the line (perhaps) still being said.
  void say_async(const std::string& text, const std::string& emotion = "", const std::string& gesture = "",
                 const std::string& kind = "follow_up") {
    vita::msg::Utterance u;
    u.text = text;
    u.emotion = emotion;
    u.gesture = gesture;
    u.meta = {{"kind", kind}};
    const auto m = u.to_message();
    node->on_message(ctx, vita::Input{"utterance", m});
  }
  // An event on `control`, as detector.vad's barge_in output sends it.
  void control(const std::string& label = "barge_in") {
    vita::msg::Event e;
    e.label = label;
    e.data = {{"onset_s", 0.25}};
    auto m = e.to_message();
    m.header.source = "coachee";
    m.header.steady_ns = vita::steady_now_ns();
    node->on_message(ctx, vita::Input{"control", m});
  }
  // Drives the node's timers until `done()` holds; false if it still does not after `limit`
  // (a node that hangs fails the test instead of hanging it).
  template <class Done>
  bool drive_until(Done done, std::chrono::seconds limit = std::chrono::seconds(60)) {
    const auto give_up = std::chrono::steady_clock::now() + limit;
    while (!done()) {
      if (std::chrono::steady_clock::now() > give_up) return false;
      std::vector<int> ids;
      for (const auto& t : ctx.timers)
        if (t.active) ids.push_back(t.id);
      for (const int id : ids) node->on_timer(ctx, id);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return true;
  }
  bool idle() const {
    for (const auto& t : ctx.timers)
      if (t.active) return false;
    return true;
  }
  void settle() {
    REQUIRE(drive_until([this] { return idle(); }));
  }
  std::vector<vita::msg::Event> spoken() const { return ctx.on<vita::msg::Event>("spoken"); }
  std::vector<vita::msg::Event> events() const { return ctx.on<vita::msg::Event>("events"); }

  vita::core::PluginRegistry registry;
  std::shared_ptr<vita::Node> node;
  vita::testing::RecordingContext ctx;
  std::vector<double> spoken_at;  // wall clock of each spoken, to order it against the peer's log
};

}  // namespace http_robots
