// actuator.misty against a fake Misty (tests/support/peers/fake_misty.py) that checks every
// call against Misty's REST API reference and raises TextToSpeechComplete over its
// WebSocket when a line has been said.
#include "http_robots.hpp"

#include <catch2/catch.hpp>

using namespace http_robots;
using Catch::Contains;

namespace {

const json kEmotions = {{"happy", "e_Joy.jpg"}, {"sad", "e_Sadness.jpg"}};
const json kGestures = {
    {"nod", {{"head", {{"Pitch", 2}, {"Roll", 0}, {"Yaw", 0}, {"Velocity", 8}}}}},
    {"wave", {{"arms", {{"RightArmPosition", 10}, {"RightArmVelocity", 80}}}, {"audio", "s_Joy.wav"}, {"volume", 40}}},
    {"open_arms", {{"head", {{"Pitch", -1}}}, {"arms", {{"LeftArmPosition", 6}, {"RightArmPosition", 6}}}}}};

json params(const Peer& peer, json more = json::object()) {
  json p = {{"url", peer.url()}, {"timeout_ms", 2000}, {"emotions", kEmotions}, {"gestures", kGestures}};
  p.update(more);
  return p;
}

std::vector<std::string> paths(const std::vector<json>& calls) {
  std::vector<std::string> out;
  for (const auto& c : calls) out.push_back(c["path"]);
  return out;
}

}  // namespace

TEST_CASE("actuator.misty: a line's emotion, gesture and text arrive as the documented calls, in order",
          "[http_robots][misty]") {
  Peer misty("fake_misty.py", {"--chars-per-second", "200"});
  RobotNode robot("actuator.misty", params(misty));
  robot.say("Tell me more about it, & what happened next?", "happy", "open_arms", "follow_up");
  robot.say("Goodbye.", "sad", "wave", "closing");

  const auto calls = misty.calls();
  CHECK(paths(calls) == std::vector<std::string>{"/api/images/display", "/api/head", "/api/arms/set", "/api/tts/speak",
                                                 "/api/images/display", "/api/arms/set", "/api/audio/play",
                                                 "/api/tts/speak"});
  for (const auto& c : calls) {
    INFO(c.dump());
    CHECK(c["method"] == "POST");
    CHECK(c["problems"].empty());  // names, types and ranges as documented
    CHECK(c["status"] == 200);
  }
  CHECK(calls[0]["body"] == json{{"FileName", "e_Joy.jpg"}});
  CHECK(calls[1]["body"] == json{{"Pitch", -1}});
  CHECK(calls[2]["body"] == json{{"LeftArmPosition", 6}, {"RightArmPosition", 6}});
  CHECK(calls[3]["body"]["Text"] == "Tell me more about it, & what happened next?");
  CHECK(calls[3]["body"]["Flush"] == false);
  CHECK(calls[6]["body"] == json{{"FileName", "s_Joy.wav"}, {"Volume", 40}});
  const std::string first_id = calls[3]["body"]["UtteranceId"], second_id = calls[7]["body"]["UtteranceId"];
  CHECK(first_id != second_id);

  // The subscription is the documented one, and each line was spoken only once Misty's
  // TextToSpeechComplete for its own id had been sent. The fake logs an event just after
  // sending it, so the last one may reach its log after the line's spoken.
  REQUIRE(misty.wait_for(
      [&](const json& r) { return r.value("ws", "") == "event" && r["message"]["utteranceId"] == second_id; }));
  bool subscribed = false;
  std::vector<double> completed_at;
  for (const auto& r : misty.log()) {
    if (r.value("ws", "") == "message") {
      CHECK(r["problems"].empty());
      subscribed = r["body"]["Operation"] == "subscribe" && r["body"]["Type"] == "TextToSpeechComplete";
    }
    if (r.value("ws", "") == "event") completed_at.push_back(r["t"]);
  }
  CHECK(subscribed);
  auto spoken = robot.spoken();  // not const: data["key"] of a key not there is null, not UB
  REQUIRE(spoken.size() == 2);
  REQUIRE(completed_at.size() == 2);
  for (std::size_t i = 0; i < 2; ++i) {
    CHECK(spoken[i].data["completion"] == "event");
    CHECK(spoken[i].data["interrupted"] == false);
    CHECK_FALSE(spoken[i].data.contains("error"));
    CHECK(robot.spoken_at[i] >= completed_at[i]);
  }
  CHECK(spoken[0].data["text"] == "Tell me more about it, & what happened next?");
  CHECK(spoken[0].data["kind"] == "follow_up");
  CHECK(spoken[0].data["utterance"] == first_id);
  CHECK(spoken[1].data["kind"] == "closing");

  // The echo gate's signal brackets each line.
  auto events = robot.events();
  REQUIRE(events.size() == 4);
  CHECK(events[0].label == "playback_start");
  CHECK(events[0].data["utterance"] == first_id);
  CHECK(events[1].label == "playback_end");
  CHECK(events[2].label == "playback_start");
  CHECK(events[3].label == "playback_end");
  CHECK(events[3].data["utterance"] == second_id);
}

TEST_CASE("actuator.misty: an emotion or gesture with no mapping is said without it, with one warning",
          "[http_robots][misty]") {
  Peer misty("fake_misty.py", {"--chars-per-second", "500"});
  RobotNode robot("actuator.misty", params(misty));
  robot.say("One.", "puzzled", "juggle");
  robot.say("Two.", "puzzled", "juggle");
  CHECK(paths(misty.calls()) == std::vector<std::string>{"/api/tts/speak", "/api/tts/speak"});
  REQUIRE(robot.spoken().size() == 2);
  const auto logs = robot.ctx.logs();
  CHECK_THAT(logs, Contains("no image for emotion 'puzzled'") && Contains("no mapping for gesture 'juggle'"));
  CHECK(logs.find("puzzled") == logs.rfind("puzzled"));  // once, not at every line
}

TEST_CASE("actuator.misty: without Misty's events, a line ends after its estimated duration", "[http_robots][misty]") {
  Peer misty("fake_misty.py", {"--no-websocket", "--chars-per-second", "500"});
  RobotNode robot("actuator.misty", params(misty, {{"chars_per_second", 100}}));
  robot.say("A line of about forty characters, said.");
  auto spoken = robot.spoken();  // not const: data["key"] of a key not there is null, not UB
  REQUIRE(spoken.size() == 1);
  CHECK(spoken[0].data["completion"] == "estimate");
  CHECK_FALSE(spoken[0].data.contains("error"));
  CHECK_THAT(robot.ctx.logs(), Contains("Misty's events"));
  CHECK(misty.calls().size() == 1);
}

TEST_CASE("actuator.misty: a robot that does not answer, answers 500 or drops the connection gets the fallback",
          "[http_robots][misty]") {
  struct Case {
    std::vector<std::string> peer;
    std::string error;
  };
  const std::vector<Case> cases = {
      {{"--stall", "/api/tts/speak"}, "/api/tts/speak: no answer within 500 ms"},
      {{"--fail", "/api/tts/speak=500"}, "/api/tts/speak: HTTP 500"},
      {{"--drop", "/api/tts/speak"}, "/api/tts/speak: "},
      {{"--stall", "/api/images/display"}, "/api/images/display: no answer within 500 ms"},
      {{"--no-events"}, "no TextToSpeechComplete for robot-0001 within"},
  };
  for (const auto& on_failure : {"skip", "stop"}) {
    for (const auto& c : cases) {
      INFO(on_failure << " " << c.peer[0]);
      Peer misty("fake_misty.py", c.peer);
      RobotNode robot("actuator.misty", params(misty, {{"timeout_ms", 500}, {"on_failure", on_failure}}));
      robot.say("Hello.", "happy", "nod");
      auto events = robot.events();
      REQUIRE(events.size() == 2);
      CHECK(events[1].label == "playback_end");  // the echo gate opens again
      CHECK_THAT(events[1].data.value("error", ""), Contains(c.error));
      CHECK_THAT(robot.ctx.logs(), Contains("line robot-0001 not said") && Contains(c.error));
      if (std::string(on_failure) == "skip") {
        REQUIRE(robot.spoken().size() == 1);
        CHECK_THAT(robot.spoken()[0].data["error"].get<std::string>(), Contains(c.error));
        CHECK(robot.ctx.stop_requests.empty());
      } else {
        CHECK(robot.spoken().empty());
        REQUIRE(robot.ctx.stop_requests.size() == 1);
        CHECK_THAT(robot.ctx.stop_requests[0], Contains("misty: " + c.error));
      }
    }
  }
}

TEST_CASE("actuator.misty: a refused connection fails the line, and the robot is tried again at the next",
          "[http_robots][misty]") {
  const int port = closed_port();
  RobotNode robot("actuator.misty", {{"url", "http://127.0.0.1:" + std::to_string(port)}, {"timeout_ms", 500}});
  robot.say("Hello.");
  robot.say("Still there?");
  auto spoken = robot.spoken();  // not const: data["key"] of a key not there is null, not UB
  REQUIRE(spoken.size() == 2);
  for (const auto& s : spoken) CHECK_THAT(s.data["error"].get<std::string>(), Contains("/api/tts/speak: "));
  CHECK_THAT(robot.ctx.logs(), Contains("Misty's events at ws://127.0.0.1:" + std::to_string(port) + "/pubsub"));
}

TEST_CASE("actuator.misty: an expression Misty refuses is a warning, and the line is still said",
          "[http_robots][misty]") {
  Peer misty("fake_misty.py", {"--fail", "/api/images/display=500", "--chars-per-second", "500"});
  RobotNode robot("actuator.misty", params(misty));
  robot.say("Hello.", "happy", "nod");
  auto spoken = robot.spoken();  // not const: data["key"] of a key not there is null, not UB
  REQUIRE(spoken.size() == 1);
  CHECK_FALSE(spoken[0].data.contains("error"));
  REQUIRE(spoken[0].data["warnings"].size() == 1);
  CHECK_THAT(spoken[0].data["warnings"][0].get<std::string>(), Contains("/api/images/display: HTTP 500"));
  CHECK(paths(misty.calls()) == std::vector<std::string>{"/api/images/display", "/api/head", "/api/tts/speak"});
}

TEST_CASE("actuator.misty refuses a mapping Misty's API would refuse, naming the entry", "[http_robots][misty]") {
  vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  const auto error_of = [&](json p) -> std::string {
    json all = {{"url", "http://127.0.0.1:9"}};
    all.update(p);
    try {
      vita::test::configured_node(registry, "actuator.misty", all);
    } catch (const vita::ConfigError& e) {
      return e.key() + " | " + e.what();
    }
    return "";
  };
  CHECK_THAT(error_of({{"gestures", {{"nod", {{"head", {{"Pitch", 7}}}}}}}}),
             Contains("gestures | gestures.nod.head.Pitch: expected a number in [-5, 5], got 7"));
  CHECK_THAT(error_of({{"gestures", {{"nod", {{"head", {{"Tilt", 1}}}}}}}}),
             Contains("gestures.nod.head.Tilt: unknown field (known: Pitch, Roll, Yaw, Velocity)"));
  CHECK_THAT(error_of({{"gestures", {{"wave", {{"arms", {{"RightArmVelocity", 101}}}}}}}}),
             Contains("gestures.wave.arms.RightArmVelocity: expected a number in [0, 100]"));
  CHECK_THAT(error_of({{"gestures", {{"wave", {{"legs", 1}}}}}}), Contains("gestures.wave.legs: unknown key"));
  CHECK_THAT(error_of({{"gestures", {{"wave", {{"volume", 20}}}}}}), Contains("a volume needs an audio file"));
  CHECK_THAT(error_of({{"emotions", {{"happy", 3}}}}), Contains("emotions | emotions.happy: expected"));
  CHECK_THAT(error_of({{"url", "192.168.1.60"}}), Contains("url | url: \"192.168.1.60\": not an http:// URL"));
  CHECK_THAT(error_of({{"url", "http://misty:99999"}}), Contains("url | url: \"http://misty:99999\": the port"));
  CHECK_THAT(error_of({{"events_url", "http://x/pubsub"}}), Contains("events_url | events_url:"));
  CHECK(error_of({{"gestures", kGestures}, {"emotions", kEmotions}}).empty());
}

TEST_CASE("actuator.misty and actuator.furhat: a pipeline stop ends a line that waits on the robot",
          "[http_robots][misty][furhat]") {
  struct Case {
    const char* plugin;
    const char* script;
    std::vector<std::string> peer;
    const char* call;
  };
  // Misty takes the line and never says it is done; Furhat never answers the blocking say.
  // Both deadlines are a minute away: the stop, not a timeout, must end the line.
  for (const auto& c : {Case{"actuator.misty", "fake_misty.py", {"--no-events"}, "/api/tts/speak"},
                        Case{"actuator.furhat", "fake_furhat.py", {"--stall", "/furhat/say"}, "/furhat/say"}}) {
    INFO(c.plugin);
    Peer robot_peer(c.script, c.peer);
    RobotNode robot(c.plugin, {{"url", robot_peer.url()}, {"timeout_ms", 60000}});
    std::thread stopper([&] {
      robot_peer.wait_for([&](const json& r) { return r.value("path", "") == c.call; }, std::chrono::seconds(60));
      robot.ctx.begin_stop();  // as the host does when the pipeline begins to stop
    });
    robot.say("Hello.");
    stopper.join();
    auto spoken = robot.spoken();
    REQUIRE(spoken.size() == 1);
    CHECK(spoken[0].data["stopped"] == true);
    CHECK(spoken[0].data["interrupted"] == true);
    CHECK_FALSE(spoken[0].data.contains("error"));
    CHECK(robot.ctx.stop_requests.empty());
  }
}
