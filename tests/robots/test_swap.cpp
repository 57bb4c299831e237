// The proof that the robot is swappable (issue 17): one session, one simulated coachee, one
// seed, one policy, run with `vita run` through each robot's speak file, says the same
// robot lines in its record, in the same order, and makes the same turns of them.
//
// A row is a speak file, the --set overrides it needs and, for a robot that talks to
// something, the fake peer that plays the robot's side (docs/robots.md, "Testing a robot");
// a robot added to configs/robots/speak/ gets a row here.
#include "swap_rows.hpp"

#include <catch2/catch.hpp>

#include <cerrno>
#include <csignal>
#include <fstream>

using Catch::Contains;
using vita::test::Peer;
using vita::test::TempDir;
using namespace vita::test::robots;

namespace {

const std::vector<Row>& rows() {
  static const std::vector<Row> all = {
      {"console", "{source}/configs/robots/speak/console.toml", {}, {}},
      {"simulated", "{source}/configs/robots/speak/simulated.toml", {}, {}},
      // A robot whose voice VITA makes: flite into actuator.speaker (WAV files, no sound card).
      {"flite_wav", "{source}/tests/fixtures/robots/speak_flite_wav.toml", {}, {}},
      // examples/robot_actuator's robot over TCP, its fake robot taking 2 ms a word.
      // Every other robot is a row too: its speak file, the --set that points it at the peer
      // ({peer}: what the peer wrote to its port file) and the peer's command.
      {"line_robot",
       "{source}/examples/robot_actuator/speak.toml",
       {"robot.port={peer}"},
       {"python3", "{source}/examples/robot_actuator/fake_robot.py", "--ms-per-word", "2"}},
      // The web face: flite and the speaker (WAV files only: no sound card here) with the face's
      // server on a free port; no browser is needed for the session to go on.
      {"webface", "{source}/configs/robots/speak/webface.toml", {"face.port=0", "robot.device=\"\""}, {}},
      // QTrobot over ROS 1: the rospy fake with its own roscore, whose URI it writes.
      {"qtrobot",
       "{source}/configs/robots/speak/qtrobot.toml",
       {"robot.master_uri={peer}", "robot.ros_ip=127.0.0.1"},
       {"/usr/bin/python3", "{source}/tests/robots/peers/fake_qtrobot.py", "--roscore"}},
      // QTrobot playing VITA's flite voice with audio/play (WAVs under the run's records), the
      // fake playing each file at 20 times its speed; its log names the files, not the text.
      {"qtrobot_vita_voice",
       "{source}/configs/robots/speak/qtrobot-vita-voice.toml",
       {"robot.master_uri={peer}", "robot.ros_ip=127.0.0.1"},
       {"/usr/bin/python3", "{source}/tests/robots/peers/fake_qtrobot.py", "--roscore", "--audio-time-scale", "0.05"},
       false},
      // Misty II and Furhat over HTTP, their fakes speaking 2000 characters a second.
      {"misty",
       "{source}/configs/robots/speak/misty.toml",
       {"robot.url=http://127.0.0.1:{peer}"},
       {"/usr/bin/python3", "{source}/tests/support/peers/fake_misty.py", "--chars-per-second", "2000"}},
      {"furhat",
       "{source}/configs/robots/speak/furhat.toml",
       {"robot.url=http://127.0.0.1:{peer}"},
       {"/usr/bin/python3", "{source}/tests/support/peers/fake_furhat.py", "--chars-per-second", "2000"}},
  };
  return all;
}

// Where the default study's week-1 session says what, by the kind of each line.
std::vector<std::string> kinds_of(const std::vector<json>& lines) {
  std::vector<std::string> kinds;
  for (const auto& l : lines) kinds.push_back(l.value("kind", ""));
  return kinds;
}

}  // namespace

TEST_CASE("one session through every robot's speak file says the same lines", "[robots][swap]") {
  std::optional<Said> reference;
  std::string reference_row;
  for (const Row& row : rows()) {
    INFO("row " << row.name << " (" << row.speak << ")");
    TempDir dir;
    const Said said = run_row(row, dir, 11, "reflector");
    INFO(said.out);
    REQUIRE(said.status == 0);
    CHECK(said.session.value("end_reason", "") == "completed");
    // The whole week-1 session: greeting, introduction, explanation, first question, one
    // decided line per answer but the last, closing.
    const auto kinds = kinds_of(said.lines);
    REQUIRE(kinds.size() == 12);
    CHECK(kinds.front() == "greeting");
    CHECK(kinds[3] == "first_question");
    CHECK(kinds.back() == "closing");
    for (const auto& l : said.lines) CHECK_FALSE(l.contains("error"));
    REQUIRE(said.turns.size() == 8);
    if (!row.peer.empty() && row.peer_logs_text) {
      std::string missing;
      INFO("peer log: " << json(said.peer_calls).dump());
      CHECK(peer_heard_in_order(said.peer_calls, said.lines, missing));
      INFO("first line the peer was not asked to say: " << missing);
    }
    if (!reference) {
      reference = said;
      reference_row = row.name;
      continue;
    }
    INFO("compared with row " << reference_row);
    CHECK(said.lines == reference->lines);
    CHECK(said.turns == reference->turns);
  }
  REQUIRE(reference);
  // The lines answer this coachee: another seed makes other lines, so equal lines above are
  // the same session, not lines that ignore the coachee.
  TempDir other;
  const Said reseeded = run_row(rows().front(), other, 12, "reflector");
  INFO(reseeded.out);
  REQUIRE(reseeded.status == 0);
  CHECK(reseeded.lines != reference->lines);
}

TEST_CASE("a fake peer that never gets ready, or exits first, fails its row with its name and stderr",
          "[robots][swap][peer]") {
  TempDir dir;
  SECTION("never writes its port: killed when the wait ends") {
    const std::string script =
        "import os, sys, time\nopen(sys.argv[1], 'w').write(str(os.getpid()))\n"
        "sys.stderr.write('waiting for a robot that is not there\\n'); sys.stderr.flush()\ntime.sleep(600)\n";
    const std::string pid_file = (dir.path() / "pid").string();
    try {
      Peer peer({"python3", "-c", script, pid_file}, dir.path(), std::chrono::milliseconds(1500));
      FAIL("the peer was taken as ready at " << peer.address());
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      CHECK_THAT(what, Contains("fake peer `python3 -c") && Contains("was not ready within 1500 ms") &&
                           Contains("never wrote its port") && Contains((dir.path() / "port").string()) &&
                           Contains("waiting for a robot that is not there"));
    }
    std::ifstream in(pid_file);
    pid_t pid = 0;
    REQUIRE(in >> pid);
    CHECK(::kill(pid, 0) == -1);
    CHECK(errno == ESRCH);
  }
  SECTION("exits before it is ready") {
    try {
      Peer peer({"python3", "-c", "import sys; sys.stderr.write('no robot here\\n'); sys.exit(3)"}, dir.path());
      FAIL("the peer was taken as ready at " << peer.address());
    } catch (const std::runtime_error& e) {
      CHECK_THAT(std::string(e.what()),
                 Contains("exited with status 3 before it was ready") && Contains("no robot here"));
    }
  }
  SECTION("a program that is not there") {
    CHECK_THROWS_WITH(Peer({"/nonexistent/fake-robot"}, dir.path()),
                      Contains("`/nonexistent/fake-robot` exited with status 127 before it was ready"));
  }
}
