// Barge-in on Misty and Furhat: a `control` event while the robot says a line stops it on the
// robot (its stop call, with the documented method and path), the line is reported as
// actuator.speaker reports a stopped line, and the next line is said as usual. Each case runs
// on both robots, against their fakes, whose speech lasts in proportion to the text and ends
// early at a stop.
#include "http_robots.hpp"

#include <catch2/catch.hpp>

#include <functional>

using namespace http_robots;
using Catch::Contains;

namespace {

struct Robot {
  std::string plugin, script;
  std::string say_path, stop_path;  // where a line is said, and stopped
  json params;
  // The robot's marker, on the call that says the next line, that it must end what it may
  // still be saying (Misty's Flush, Furhat's abort): `set` after a stop it did not confirm.
  std::function<void(const json& say_call, bool set)> check_flush;
};

std::vector<Robot> robots() {
  return {
      {"actuator.misty",
       "fake_misty.py",
       "/api/tts/speak",
       "/api/tts/stop",
       {{"gestures", {{"nod", {{"head", {{"Pitch", 2}}}}}}}},
       [](const json& c, bool set) { CHECK(c["body"]["Flush"] == set); }},
      {"actuator.furhat",
       "fake_furhat.py",
       "/furhat/say",
       "/furhat/say/stop",
       {{"attend", ""}, {"gestures", {{"nod", "Nod"}}}},
       [](const json& c, bool set) { CHECK(c["query"].value("abort", "false") == (set ? "true" : "false")); }},
  };
}

json params(const Robot& r, const Peer& peer, json more = json::object()) {
  json p = {{"url", peer.url()}, {"timeout_ms", 2000}};
  p.update(r.params);
  p.update(more);
  return p;
}

// Long enough at 10 characters a second (8 s) that a stop sent once the say has arrived comes
// while the robot is still saying it, even on a busy machine.
const std::string kLongLine = "This line takes the robot a good while to say, long enough to be interrupted.";

}  // namespace

TEST_CASE("a barge-in mid-line stops it on the robot, and the next line is said", "[http_robots][barge_in]") {
  for (const auto& r : robots()) {
    INFO(r.plugin);
    Peer peer(r.script, {"--chars-per-second", "10"});
    RobotNode robot(r.plugin, params(r, peer));
    robot.say_async(kLongLine, "", "nod");
    REQUIRE(robot.drive_until([&] { return !calls_to(peer, r.say_path).empty(); }));
    CHECK(robot.spoken().empty());  // the line is being said
    robot.control("barge_in");
    REQUIRE(robot.drive_until([&] { return robot.spoken().size() == 1; }));
    robot.settle();

    const auto say = calls_to(peer, r.say_path).at(0);
    const auto stops = calls_to(peer, r.stop_path);
    REQUIRE(stops.size() == 1);
    CHECK(stops[0]["method"] == "POST");
    CHECK(stops[0]["problems"].empty());  // as the robot's API documents it
    CHECK(stops[0]["status"] == 200);
    CHECK(stops[0]["stopped"] == 1);  // the robot was saying the line when the stop came
    CHECK(stops[0]["t"].get<double>() < say["t"].get<double>() + say["speech_s"].get<double>());

    // Reported as actuator.speaker reports a stopped line: interrupted, with the control event.
    auto spoken = robot.spoken();
    CHECK(spoken[0].data["text"] == kLongLine);
    CHECK(spoken[0].data["interrupted"] == true);
    CHECK(spoken[0].data["barge_in"]["label"] == "barge_in");
    CHECK(spoken[0].data["barge_in"]["source"] == "coachee");
    CHECK(spoken[0].data["barge_in"]["data"]["onset_s"] == 0.25);
    CHECK(spoken[0].data["barge_in"].contains("handled_after_ms"));
    CHECK_FALSE(spoken[0].data.contains("error"));
    auto events = robot.events();
    REQUIRE(events.size() == 2);
    CHECK(events[1].label == "playback_end");
    CHECK(events[1].data["interrupted"] == true);

    // The next line is said as usual, to its own end.
    robot.say("And now the next one.");
    spoken = robot.spoken();
    REQUIRE(spoken.size() == 2);
    CHECK(spoken[1].data["text"] == "And now the next one.");
    CHECK(spoken[1].data["interrupted"] == false);
    CHECK_FALSE(spoken[1].data.contains("error"));
    const auto says = calls_to(peer, r.say_path);
    REQUIRE(says.size() == 2);
    r.check_flush(says[1], false);  // the robot stopped: nothing left to end
  }
}

TEST_CASE("a stop on control ends Furhat's say on the robot, whatever on_barge_in says", "[http_robots][barge_in]") {
  Peer furhat("fake_furhat.py", {"--chars-per-second", "10"});
  RobotNode robot("actuator.furhat", params(robots()[1], furhat, {{"on_barge_in", "ignore"}}));
  robot.say_async(kLongLine);
  REQUIRE(robot.drive_until([&] { return !calls_to(furhat, "/furhat/say").empty(); }));
  robot.control("stop");
  REQUIRE(robot.drive_until([&] { return robot.spoken().size() == 1; }));
  robot.settle();
  const auto stop = calls_to(furhat, "/furhat/say/stop").at(0);
  CHECK(stop["query"].empty());  // the Remote API's stop takes no values
  CHECK(stop["body"].is_null());
  bool said_stopped = false;
  for (const auto& record : furhat.log())
    if (record.contains("say_stopped")) said_stopped = record["say_stopped"] == kLongLine;
  CHECK(said_stopped);
  CHECK(robot.spoken()[0].data["barge_in"]["label"] == "stop");
}

TEST_CASE("a barge-in when nothing is being said, or with on_barge_in = \"ignore\", does nothing",
          "[http_robots][barge_in]") {
  for (const auto& r : robots()) {
    INFO(r.plugin);
    Peer peer(r.script, {"--chars-per-second", "500"});
    RobotNode robot(r.plugin, params(r, peer));
    robot.control("barge_in");
    robot.control("stop");
    robot.settle();
    CHECK(calls_to(peer, r.say_path).empty());
    CHECK(calls_to(peer, r.stop_path).empty());
    CHECK(robot.events().empty());
    robot.say("Hello there.");
    robot.control("barge_in");  // after the line: nothing to stop
    robot.settle();
    REQUIRE(robot.spoken().size() == 1);
    CHECK(robot.spoken()[0].data["interrupted"] == false);
    CHECK(calls_to(peer, r.stop_path).empty());
  }
  for (const auto& r : robots()) {
    INFO(r.plugin << " on_barge_in = ignore");
    Peer peer(r.script, {"--chars-per-second", "20"});
    RobotNode robot(r.plugin, params(r, peer, {{"on_barge_in", "ignore"}}));
    robot.say_async("A line said to its end.");
    REQUIRE(robot.drive_until([&] { return !calls_to(peer, r.say_path).empty(); }));
    robot.control("barge_in");
    robot.settle();
    CHECK(calls_to(peer, r.stop_path).empty());
    REQUIRE(robot.spoken().size() == 1);
    CHECK(robot.spoken()[0].data["interrupted"] == false);
  }
}

TEST_CASE("a robot that does not answer the stop call does not hold up the session", "[http_robots][barge_in]") {
  for (const auto& r : robots()) {
    INFO(r.plugin);
    Peer peer(r.script, {"--chars-per-second", "10", "--stall", r.stop_path});
    RobotNode robot(r.plugin, params(r, peer, {{"timeout_ms", 500}}));
    robot.say_async(kLongLine);
    REQUIRE(robot.drive_until([&] { return !calls_to(peer, r.say_path).empty(); }));
    robot.control("barge_in");
    // The line is reported stopped without waiting for the robot's answer.
    REQUIRE(robot.drive_until([&] { return robot.spoken().size() == 1; }));
    CHECK(robot.spoken()[0].data["interrupted"] == true);
    robot.settle();  // the stop call ends at its timeout
    CHECK_THAT(robot.ctx.logs(), Contains(r.stop_path + ": no answer within 500 ms"));

    // The robot may still be saying the stopped line: the next line ends it, and is said.
    robot.say("Next.");
    auto spoken = robot.spoken();
    REQUIRE(spoken.size() == 2);
    CHECK_FALSE(spoken[1].data.contains("error"));
    CHECK(spoken[1].data["interrupted"] == false);
    const auto says = calls_to(peer, r.say_path);
    REQUIRE(says.size() == 2);
    r.check_flush(says[1], true);
  }
}
