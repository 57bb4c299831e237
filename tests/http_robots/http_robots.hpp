// What the tests of actuator.misty and actuator.furhat share: a fake robot
// (vita_test/robot_peer.hpp) and the real plugin's node driven as the node host drives it.
#pragma once

#include <vita_test/plugin_node.hpp>
#include <vita_test/robot_peer.hpp>
#include <vita_test/temp_dir.hpp>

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

  void say(const std::string& text, const std::string& emotion = "", const std::string& gesture = "",
           const std::string& kind = "follow_up") {
    vita::msg::Utterance u;
    u.text = text;
    u.emotion = emotion;
    u.gesture = gesture;
    u.meta = {{"kind", kind}};
    const auto m = u.to_message();
    node->on_message(ctx, vita::Input{"utterance", m});
  }
  std::vector<vita::msg::Event> spoken() const { return ctx.on<vita::msg::Event>("spoken"); }
  std::vector<vita::msg::Event> events() const { return ctx.on<vita::msg::Event>("events"); }

  vita::core::PluginRegistry registry;
  std::shared_ptr<vita::Node> node;
  vita::testing::RecordingContext ctx;
  std::vector<double> spoken_at;  // wall clock of each spoken, to order it against the peer's log
};

}  // namespace http_robots
