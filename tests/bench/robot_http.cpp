// The HTTP robots, utterance to the robot's interface: actuator.misty and actuator.furhat, the
// real plugins called as the node host calls them, against the fake robots of the tests
// (tests/support/peers/, real HTTP and, for Misty, a real WebSocket on 127.0.0.1). Per line:
// from on_message to the robot's receipt of the speaking call (POST /api/tts/speak, POST
// /furhat/say), after the line's expression calls; and to `spoken`, with a robot that speaks
// instantly, so that what is left is the protocol (Misty: her TextToSpeechComplete event) and
// the node's 5 ms look at the line being said (its timer, driven here as the host drives it).
// The fake's own Python HTTP handling is inside both figures.
#include "node_bench.hpp"

#include <vita_test/robot_peer.hpp>

#include <vita/testing.hpp>
#include <vita/vita.hpp>

#include <cstdio>
#include <stdexcept>
#include <thread>
#include <vector>

namespace vita_bench {

namespace {

using nlohmann::json;

double wall_s() { return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count(); }

const std::vector<std::string> kLines = {
    "Hello, it is good to see you again.",
    "Tell me more about it: what made that moment special for you?",
    "That sounds like a lovely afternoon by the river with your sister.",
    "Take your time.",
    "Thank you for sharing that with me. I will see you next week, when we will talk about gratitude.",
};

struct Robot {
  const char* plugin;
  const char* peer;
  const char* speak_path;
  json params;
};

json run_robot(const Robot& robot, int lines) {
  vita::test::RobotPeer peer(fs::path(VITA_BENCH_SOURCE_DIR) / "tests" / "support" / "peers" / robot.peer,
                             {"--chars-per-second", "1000000"});
  json params = robot.params;
  params["url"] = "http://127.0.0.1:" + std::to_string(peer.port());
  auto node = configured_node(robot.plugin, params);
  vita::testing::RecordingContext ctx("robot");
  node->start(ctx);
  std::vector<double> sent_at, to_spoken;
  for (int i = 0; i < lines; ++i) {
    vita::msg::Utterance u;
    u.text = kLines[static_cast<std::size_t>(i) % kLines.size()];
    u.emotion = "happy";
    u.gesture = "nod";
    u.meta = {{"kind", "follow_up"}};
    const auto m = u.to_message();
    const auto t0 = std::chrono::steady_clock::now();
    sent_at.push_back(wall_s());
    node->on_message(ctx, vita::Input{"utterance", m});
    // A line is followed on a timer (so that a barge-in is heard meanwhile): driven here as
    // the node host drives it, a tick per period, until the line is spoken.
    while (ctx.on<vita::msg::Event>("spoken").size() < static_cast<std::size_t>(i + 1)) {
      auto period = std::chrono::nanoseconds(0);
      for (const auto& t : std::vector(ctx.timers))
        if (t.active) {
          node->on_timer(ctx, t.id);
          period = t.period;
        }
      if (period.count() == 0) throw std::runtime_error(std::string(robot.plugin) + ": a line not followed");
      std::this_thread::sleep_for(period);
    }
    to_spoken.push_back(us_since(t0));
  }
  node->stop(ctx);
  const auto spoken = ctx.on<vita::msg::Event>("spoken");
  if (spoken.size() != static_cast<std::size_t>(lines))
    throw std::runtime_error(std::string(robot.plugin) + ": lines lost");
  for (const auto& s : spoken)
    if (s.data.contains("error")) throw std::runtime_error(std::string(robot.plugin) + ": " + s.data["error"].dump());
  std::vector<double> to_call;
  for (const auto& c : peer.calls())
    if (c["path"] == robot.speak_path) to_call.push_back((c["t"].get<double>() - sent_at[to_call.size()]) * 1e6);
  if (to_call.size() != sent_at.size()) throw std::runtime_error(std::string(robot.plugin) + ": calls lost");
  json r;
  r["calls_per_line"] = peer.calls().size() / static_cast<std::size_t>(lines);
  r["to_speak_call"] = to_json(summarize(to_call));
  r["to_spoken"] = to_json(summarize(to_spoken));
  print_stats_row((std::string(robot.plugin) + ": utterance to " + robot.speak_path).c_str(), r["to_speak_call"]);
  print_stats_row((std::string(robot.plugin) + ": utterance to spoken (instant speech)").c_str(), r["to_spoken"]);
  return r;
}

}  // namespace

json run_robot_http(const Settings& settings) {
  const int lines = settings.quick ? 20 : 300;
  std::printf("\n== HTTP robots, utterance to the robot's call (real plugins, fake robots on 127.0.0.1, %d lines) ==\n",
              lines);
  std::printf("  %-58s %6s %10s %10s %10s\n", "", "n", "p50 us", "p99 us", "max us");
  const std::vector<Robot> robots = {
      {"actuator.misty",
       "fake_misty.py",
       "/api/tts/speak",
       {{"emotions", {{"happy", "e_Joy.jpg"}}}, {"gestures", {{"nod", {{"head", {{"Pitch", 2}, {"Velocity", 8}}}}}}}}},
      {"actuator.furhat",
       "fake_furhat.py",
       "/furhat/say",
       {{"emotions", {{"happy", "BigSmile"}}}, {"gestures", {{"nod", "Nod"}}}}},
  };
  json result;
  result["note"] = "the line's expression calls come first (Misty: image, head; Furhat: attend, two gestures)";
  for (const auto& r : robots) result[r.plugin] = run_robot(r, lines);
  return result;
}

}  // namespace vita_bench
