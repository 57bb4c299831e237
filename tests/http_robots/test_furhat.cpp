// actuator.furhat against a fake Furhat (tests/support/peers/fake_furhat.py) that checks
// every call against the Remote API's reference and answers a blocking say when the line
// has been said.
#include "http_robots.hpp"

#include <catch2/catch.hpp>

#include <set>

using namespace http_robots;
using Catch::Contains;

namespace {

const json kEmotions = {{"happy", "BigSmile"}, {"calm", ""}};
const json kGestures = {{"nod", "Nod"}, {"lean_forward", "BrowRaise"}, {"shrug", "Shrug"}};

json params(const Peer& peer, json more = json::object()) {
  json p = {{"url", peer.url()}, {"timeout_ms", 2000}, {"emotions", kEmotions}, {"gestures", kGestures}};
  p.update(more);
  return p;
}

// The calls of the lines: all but the reading of the gesture list at start.
std::vector<json> line_calls(const Peer& peer) {
  std::vector<json> out;
  for (const auto& c : peer.calls())
    if (c["path"] != "/furhat/gestures") out.push_back(c);
  return out;
}

}  // namespace

TEST_CASE("actuator.furhat: a line's attention, gestures and text arrive as the documented calls, in order",
          "[http_robots][furhat]") {
  Peer furhat("fake_furhat.py", {"--chars-per-second", "100"});
  RobotNode robot("actuator.furhat", params(furhat));
  const std::string text = "Ça va? Tell me more: what happened & who was there (100% honest)?";
  robot.say(text, "happy", "nod", "follow_up");
  robot.say("Take your time.", "calm", "lean_forward", "new_episode");

  const auto calls = line_calls(furhat);
  REQUIRE(calls.size() == 7);
  for (const auto& c : calls) {
    INFO(c.dump());
    CHECK(c["method"] == "POST");
    CHECK(c["problems"].empty());  // every value in the query, as documented
    CHECK(c["status"] == 200);
    CHECK(c["body"].is_null());
  }
  CHECK(calls[0]["path"] == "/furhat/attend");
  CHECK(calls[0]["query"] == json{{"user", "CLOSEST"}});
  CHECK(calls[1]["path"] == "/furhat/gesture");
  CHECK(calls[1]["query"] == json{{"name", "BigSmile"}, {"blocking", "false"}});
  CHECK(calls[2]["query"] == json{{"name", "Nod"}, {"blocking", "false"}});
  CHECK(calls[3]["path"] == "/furhat/say");
  CHECK(calls[3]["query"] == json{{"text", text}, {"blocking", "true"}});  // the text arrives as sent
  // "calm" maps to no gesture on purpose: the second line makes only lean_forward's.
  CHECK(calls[4]["path"] == "/furhat/attend");
  CHECK(calls[5]["query"] == json{{"name", "BrowRaise"}, {"blocking", "false"}});
  CHECK(calls[6]["query"]["text"] == "Take your time.");

  // Each line is spoken once the blocking say has answered, after the robot said it.
  auto spoken = robot.spoken();  // not const: data["key"] of a key not there is null, not UB
  REQUIRE(spoken.size() == 2);
  CHECK(robot.spoken_at[0] >= calls[3]["t"].get<double>() + calls[3]["delay_s"].get<double>());
  CHECK(robot.spoken_at[1] >= calls[6]["t"].get<double>() + calls[6]["delay_s"].get<double>());
  CHECK(spoken[0].data["completion"] == "blocking_say");
  CHECK(spoken[0].data["text"] == text);
  CHECK(spoken[0].data["kind"] == "follow_up");
  CHECK_FALSE(spoken[0].data.contains("error"));
  auto events = robot.events();
  REQUIRE(events.size() == 4);
  CHECK(events[0].label == "playback_start");
  CHECK(events[1].label == "playback_end");
  CHECK(events[1].data["utterance"] == spoken[0].data["utterance"]);
  CHECK(robot.ctx.logs().find("'calm'") == std::string::npos);  // "" is no gesture on purpose, not a gap
}

TEST_CASE("actuator.furhat: a gesture the robot does not have is a warning, and the line is still said",
          "[http_robots][furhat]") {
  Peer furhat("fake_furhat.py", {"--chars-per-second", "500"});
  RobotNode robot("actuator.furhat", params(furhat, {{"attend", ""}}));
  robot.say("Who knows?", "", "shrug");  // "Shrug" is no Furhat gesture: the robot answers 400
  robot.say("Who knows!", "", "wave");   // no mapping at all
  const auto calls = line_calls(furhat);
  REQUIRE(calls.size() == 3);
  CHECK(calls[0]["path"] == "/furhat/gesture");
  CHECK(calls[0]["status"] == 400);
  auto spoken = robot.spoken();  // not const: data["key"] of a key not there is null, not UB
  REQUIRE(spoken.size() == 2);
  CHECK_FALSE(spoken[0].data.contains("error"));
  CHECK_THAT(spoken[0].data["warnings"][0].get<std::string>(), Contains("HTTP 400") && Contains("Shrug not found"));
  CHECK_THAT(robot.ctx.logs(), Contains("no Furhat gesture for gesture 'wave'"));
}

TEST_CASE("actuator.furhat: a robot that does not answer, answers 500 or drops the connection gets the fallback",
          "[http_robots][furhat]") {
  struct Case {
    std::vector<std::string> peer;
    std::string error;
  };
  const std::vector<Case> cases = {
      // A blocking say may take the line's estimated length (0.5 s for "Hello.") and then the timeout.
      {{"--stall", "/furhat/say"}, "/furhat/say: no answer within 1000 ms"},
      {{"--fail", "/furhat/say=500"}, "/furhat/say: HTTP 500"},
      {{"--drop", "/furhat/say"}, "/furhat/say: "},
      {{"--stall", "/furhat/attend"}, "/furhat/attend: no answer within 500 ms"},
      {{"--fail", "/furhat/say=503@2"}, "/furhat/say: HTTP 503"},
  };
  for (const auto& on_failure : {"skip", "stop"}) {
    for (const auto& c : cases) {
      INFO(on_failure << " " << c.peer[1]);
      Peer furhat("fake_furhat.py", c.peer);
      RobotNode robot("actuator.furhat", params(furhat, {{"timeout_ms", 500}, {"on_failure", on_failure}}));
      const bool second = c.peer[1].find("@2") != std::string::npos;
      if (second) robot.say("First.", "happy", "nod");
      robot.say("Hello.", "happy", "nod");
      auto events = robot.events();
      REQUIRE(events.size() == (second ? 4u : 2u));
      CHECK(events.back().label == "playback_end");
      CHECK_THAT(events.back().data.value("error", ""), Contains(c.error));
      const std::string id = second ? "robot-0002" : "robot-0001";
      CHECK_THAT(robot.ctx.logs(), Contains("line " + id + " not said") && Contains(c.error));
      if (std::string(on_failure) == "skip") {
        REQUIRE(robot.spoken().size() == (second ? 2u : 1u));
        CHECK_THAT(robot.spoken().back().data["error"].get<std::string>(), Contains(c.error));
        CHECK(robot.ctx.stop_requests.empty());
      } else {
        CHECK(robot.spoken().size() == (second ? 1u : 0u));
        REQUIRE(robot.ctx.stop_requests.size() == 1);
        CHECK_THAT(robot.ctx.stop_requests[0], Contains("furhat: " + c.error));
      }
    }
  }
}

TEST_CASE("actuator.furhat: a refused connection fails the line", "[http_robots][furhat]") {
  RobotNode robot("actuator.furhat",
                  {{"url", "http://127.0.0.1:" + std::to_string(closed_port())}, {"timeout_ms", 500}});
  robot.say("Hello.");
  REQUIRE(robot.spoken().size() == 1);
  CHECK_THAT(robot.spoken()[0].data["error"].get<std::string>(), Contains("/furhat/attend: "));
}

TEST_CASE("actuator.furhat: the Remote API's port is taken when the URL names none", "[http_robots][furhat]") {
  vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  CHECK_THROWS_WITH(vita::test::configured_node(registry, "actuator.furhat", {{"url", "furhat.local"}}),
                    Contains("url: \"furhat.local\": not an http:// URL"));
  CHECK_THROWS_WITH(vita::test::configured_node(registry, "actuator.furhat", {{"gestures", {{"nod", 1}}}}),
                    Contains("gestures.nod: expected the robot's name for it (a string), got 1"));
  // Nothing listens on 127.0.0.1:54321 here: the refused call names the port the URL left out.
  RobotNode robot("actuator.furhat", {{"url", "http://127.0.0.1"}, {"timeout_ms", 300}, {"attend", ""}});
  robot.say("Hi.");
  REQUIRE(robot.spoken().size() == 1);
  CHECK_THAT(robot.spoken()[0].data["error"].get<std::string>(), Contains("54321"));
}

TEST_CASE("actuator.furhat: at start a mapped gesture the robot does not list is a warning and a status event",
          "[http_robots][furhat][gestures]") {
  Peer furhat("fake_furhat.py", {"--chars-per-second", "500", "--without", "Nod,BigSmile"});
  RobotNode robot("actuator.furhat", params(furhat, {{"attend", ""}}));
  const auto lists = calls_to(furhat, "/furhat/gestures");
  REQUIRE(lists.size() == 1);
  CHECK(lists[0]["method"] == "GET");
  CHECK_THAT(robot.ctx.logs(),
             Contains("gesture \"nod\" maps to \"Nod\", which the robot's gesture list does not have"));
  CHECK_THAT(robot.ctx.logs(),
             Contains("emotion \"happy\" maps to \"BigSmile\", which the robot's gesture list does not have"));
  CHECK(robot.ctx.logs().find("BrowRaise") == std::string::npos);  // lean_forward's is there
  CHECK(robot.ctx.logs().find("\"calm\"") == std::string::npos);   // "" is no gesture, on purpose

  // The status events go out with the first line, when the session's record is open.
  robot.say("Hello.");
  const auto status = robot.ctx.on<vita::msg::Event>("status");
  REQUIRE(status.size() == 3);
  std::set<std::string> named;
  for (const auto& e : status) {
    CHECK(e.label == "gesture_unknown");
    named.insert(e.data.value("furhat_name", ""));
  }
  CHECK(named == std::set<std::string>{"Nod", "BigSmile", "Shrug"});  // Shrug: no built-in gesture
}

TEST_CASE("actuator.furhat: a robot whose gesture list cannot be read is not checked",
          "[http_robots][furhat][gestures]") {
  Peer furhat("fake_furhat.py", {"--chars-per-second", "500", "--fail", "/furhat/gestures=404"});
  RobotNode robot("actuator.furhat", params(furhat, {{"attend", ""}}));
  CHECK_THAT(robot.ctx.logs(), Contains("gesture list") && Contains("not checked"));
  robot.say("Hello.");
  CHECK(robot.ctx.on<vita::msg::Event>("status").empty());
  REQUIRE(robot.spoken().size() == 1);
  CHECK_FALSE(robot.spoken()[0].data.contains("error"));
}
