// examples/robot_actuator's robot (example.line_robot, built in the tree from the example's
// source) in whole sessions against its fake robot: the robot file's names for VITA's
// emotions and gestures, and a robot that cannot speak, hangs or is not there.
#include "swap_rows.hpp"

#include <catch2/catch.hpp>

#include <set>

using Catch::Contains;
using vita::test::TempDir;
using namespace vita::test::robots;

namespace {

Row line_robot(std::vector<std::string> peer_options = {}, std::vector<std::string> set = {}) {
  Row row{"line_robot",
          "{source}/examples/robot_actuator/speak.toml",
          {"robot.port={peer}"},
          {"python3", "{source}/examples/robot_actuator/fake_robot.py"}};
  row.peer.insert(row.peer.end(), peer_options.begin(), peer_options.end());
  row.set.insert(row.set.end(), set.begin(), set.end());
  return row;
}

}  // namespace

TEST_CASE("the line robot sends each line with the robot file's names for its emotion and gesture",
          "[robots][line_robot]") {
  TempDir dir;
  const Said said = run_row(line_robot(), dir, 5, "storyteller");
  INFO(said.out);
  REQUIRE(said.status == 0);
  REQUIRE(said.peer_calls.size() == said.lines.size());
  // speak.toml's maps: happy -> smile, wave -> wave, curious -> interested, lean_forward -> lean.
  CHECK(said.peer_calls.front().at("emotion") == "smile");  // the greeting: happy, wave
  CHECK(said.peer_calls.front().at("gesture") == "wave");
  CHECK(said.peer_calls.at(3).at("emotion") == "interested");  // the first question: curious, lean_forward
  CHECK(said.peer_calls.at(3).at("gesture") == "lean");
  CHECK(said.peer_calls.back().at("gesture") == "wave");  // the closing: bye
  const std::set<std::string> robot_emotions = {"smile", "neutral", "interested", "concerned"};
  for (std::size_t i = 0; i < said.peer_calls.size(); ++i) {
    const auto& call = said.peer_calls[i];
    INFO(call.dump());
    CHECK(call.at("id") == i + 1);
    CHECK(call.at("say") == said.lines[i].at("text"));
    CHECK(robot_emotions.count(call.at("emotion").get<std::string>()) == 1);
  }
}

TEST_CASE("a word missing from the robot file's map is sent as none, with a warning", "[robots][line_robot]") {
  TempDir dir;
  const Said said = run_row(line_robot({}, {"robot.emotions={ happy = \"smile\" }"}), dir, 5, "storyteller");
  INFO(said.out);
  REQUIRE(said.status == 0);
  REQUIRE(said.peer_calls.size() > 3);
  CHECK(said.peer_calls.front().at("emotion") == "smile");
  CHECK(said.peer_calls.at(3).at("emotion") == "");
  CHECK(said.peer_calls.at(3).at("gesture") == "lean");  // the gestures map is still speak.toml's
  CHECK_THAT(said.out, Contains("emotion \"curious\" is not in the robot file's emotions map; sending none"));
}

TEST_CASE("a robot that cannot say a line, hangs or is not there ends the session as robot_failed",
          "[robots][line_robot]") {
  TempDir dir;
  Said said;
  std::string detail;
  SECTION("it answers with an error") {
    said = run_row(line_robot({"--fail", "battery low"}), dir, 5, "storyteller");
    detail = "could not say the line: battery low";
  }
  SECTION("it never answers") {
    said = run_row(line_robot({"--silent"}, {"robot.timeout_ms=300"}), dir, 5, "storyteller");
    detail = "did not answer within 300 ms";
  }
  SECTION("nothing listens at its address") {
    Row row = line_robot();
    row.peer.clear();
    row.set = {"robot.port=1"};
    said = run_row(row, dir, 5, "storyteller");
    detail = "cannot reach the robot at 127.0.0.1:1: Connection refused";
  }
  INFO(said.out);
  CHECK(said.status == 3);  // the tree failed
  CHECK(said.session.value("end_reason", "") == "robot_failed");
  CHECK_THAT(said.session.value("end_detail", ""), Contains(detail));
  REQUIRE(said.lines.size() == 1);  // the greeting, not said
  CHECK_THAT(said.lines[0].value("error", ""), Contains(detail));
  CHECK_THAT(said.out, Contains("robot failed: ") && Contains(detail));
}

TEST_CASE("on_error = \"skip\" logs a line the robot could not say, and the session goes on", "[robots][line_robot]") {
  TempDir dir;
  const Said said = run_row(line_robot({"--fail", "muted"}, {"robot.on_error=skip"}), dir, 5, "storyteller");
  INFO(said.out);
  REQUIRE(said.status == 0);
  CHECK(said.session.value("end_reason", "") == "completed");
  CHECK(said.lines.size() == 12);
  CHECK_THAT(said.out, Contains("line 1 not said: the robot at 127.0.0.1:") && Contains("muted"));
}
