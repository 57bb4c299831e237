// Whole sessions through the shipped speak files (configs/robots/speak/misty.toml and
// furhat.toml) with the real `vita` binary: the session parts, the template language back-end,
// answers typed on stdin by a console coachee, and the robot's address set with
// --set robot.url=... to a fake robot.
#include "http_robots.hpp"

#include <vita_test/process.hpp>
#include <vita_test/records.hpp>

#include <catch2/catch.hpp>

#include <set>

using namespace http_robots;
using Catch::Contains;
using vita::test::kEightAnswers;
using vita::test::read_json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;

namespace {

// The prescripted session with the console's speaking half replaced by a robot's.
fs::path write_pipeline(const TempDir& dir, const std::string& robot) {
  const auto configs = fs::path(VITA_SOURCE_DIR) / "configs";
  std::string includes;
  for (const auto* part : {"parts/session-nodes.toml", "parts/session-tree.toml", "policies/scripted.toml",
                           "language/template.toml", "safety/local.toml"})
    includes += "\"" + (configs / part).string() + "\", ";
  includes += "\"" + (configs / "robots" / "speak" / (robot + ".toml")).string() + "\"";
  return dir.write("session.toml", "include = [" + includes +
                                       "]\n\n"
                                       "[pipeline]\nname = \"http-robot-session\"\nlog_level = \"warn\"\n\n"
                                       "[[node]]\nid = \"coachee\"\nplugin = \"sensor.console\"\n"
                                       "params = { stop_at_eof = false }\ninputs = { spoken = \"robot/spoken\" }\n");
}

struct Session {
  vita::test::CommandResult run;
  json meta;
};

Session run_session(const TempDir& dir, const std::string& robot, const Peer& peer,
                    const std::vector<std::string>& sets = {}) {
  const auto pipeline = write_pipeline(dir, robot);
  const auto answers = dir.write("answers.txt", kEightAnswers);
  std::string cmd = "env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " + shell_quote(pipeline.string()) +
                    " --coachee P01 --week 1 --set " + shell_quote("robot.url=" + peer.url()) + " --set " +
                    shell_quote("session.records=\"" + (dir.path() / "records").string() + "\"");
  for (const auto& s : sets) cmd += " --set " + shell_quote(s);
  Session s;
  s.run = run_command(cmd + " < " + shell_quote(answers.string()));
  for (const auto& e : fs::directory_iterator(dir.path() / "records" / "P01"))
    s.meta = read_json(e.path() / "session.json");
  return s;
}

}  // namespace

TEST_CASE("a whole session through speak/misty.toml runs to its closing line against a fake Misty",
          "[http_robots][misty][session]") {
  TempDir dir;
  Peer misty("fake_misty.py", {"--chars-per-second", "2000"});
  const auto s = run_session(dir, "misty", misty);
  INFO(s.run.out);
  REQUIRE(s.run.status == 0);
  CHECK(s.meta["end_reason"] == "completed");

  std::vector<json> speaks;
  std::set<std::string> ids;
  for (const auto& c : misty.calls()) {
    INFO(c.dump());
    CHECK(c["problems"].empty());  // the shipped mapping is within the documented API
    CHECK(c["status"] == 200);
    if (c["path"] == "/api/tts/speak") {
      speaks.push_back(c);
      ids.insert(c["body"]["UtteranceId"].get<std::string>());
    }
  }
  REQUIRE(speaks.size() >= 10);  // greeting ... closing
  CHECK(ids.size() == speaks.size());
  CHECK_THAT(speaks.back()["body"]["Text"].get<std::string>(), Contains("next week"));
  // The exercise's emotions became eye images.
  CHECK(misty.wait_for([](const json& r) { return r.value("path", "") == "/api/images/display"; }));
}

TEST_CASE("a whole session through speak/furhat.toml runs to its closing line against a fake Furhat",
          "[http_robots][furhat][session]") {
  TempDir dir;
  Peer furhat("fake_furhat.py", {"--chars-per-second", "2000"});
  const auto s = run_session(dir, "furhat", furhat);
  INFO(s.run.out);
  REQUIRE(s.run.status == 0);
  CHECK(s.meta["end_reason"] == "completed");
  std::size_t says = 0;
  std::string last;
  for (const auto& c : furhat.calls()) {
    INFO(c.dump());
    CHECK(c["problems"].empty());
    CHECK(c["status"] == 200);  // every mapped gesture is one the robot has
    if (c["path"] == "/furhat/say") {
      ++says;
      last = c["query"]["text"];
      CHECK(c["query"]["blocking"] == "true");
    }
  }
  CHECK(says >= 10);
  CHECK_THAT(last, Contains("next week"));
}

TEST_CASE("a robot that fails mid-session ends it as robot_failed, or stops it with on_failure = \"stop\"",
          "[http_robots][session]") {
  {
    TempDir dir;
    Peer misty("fake_misty.py", {"--chars-per-second", "2000", "--fail", "/api/tts/speak=500@3"});
    const auto s = run_session(dir, "misty", misty);
    INFO(s.run.out);
    CHECK(s.run.status == 3);
    CHECK(s.meta["end_reason"] == "robot_failed");
    CHECK_THAT(s.meta["end_detail"].get<std::string>(), Contains("/api/tts/speak: HTTP 500"));
  }
  {
    TempDir dir;
    Peer furhat("fake_furhat.py", {"--chars-per-second", "2000", "--stall", "/furhat/say@3"});
    const auto s = run_session(dir, "furhat", furhat, {"robot.on_failure=\"stop\"", "robot.timeout_ms=500"});
    INFO(s.run.out);
    CHECK(s.meta["end_reason"] == "stopped before the session ended");
    CHECK_THAT(s.meta["end_detail"].get<std::string>(), Contains("furhat: /furhat/say: no answer within"));
  }
}
