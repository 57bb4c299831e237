// Whole sessions through actuator.qtrobot against a real ROS master (roscore on loopback, on
// a port of its own) and the rospy fake QTrobot: the lines reach the robot as its calls, in
// order; a master that is not there is a clear error; a master killed and restarted
// mid-session is survived, and the record says so.
#include "qtrobot_session.hpp"

#include <catch2/catch.hpp>

using namespace ros_test;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;

namespace {

// roscore, the fake robot (40 ms per character: the session lasts long enough to break things
// in the middle) and a whole session running in the background.
struct SessionUnderWay {
  const TempDir& dir;
  int port = free_port();
  Child core = start_roscore(port, dir.path());
  Child robot = start_fake(VITA_SOURCE_DIR, dir.path(), {"--ms-per-char", "40"});
  Child run{{"sh", "-c", "exec " + vita_run_command(dir, "--set robot.retry_interval_s=0.2")}, dir / "vita.out"};

  explicit SessionUnderWay(const TempDir& d) : dir(d) {}

  std::vector<json> talk_entries(const std::string& log = "fake.jsonl") const {
    return with(json_lines(dir / log), "call", "talkText");
  }
  // Returns once the robot has logged `n` talkText starts and ends.
  void wait_for_talk_entries(std::size_t n) const {
    for (int i = 0; i < 1200 && talk_entries().size() < n; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    REQUIRE(talk_entries().size() >= n);
  }
  void restart_roscore() { core = start_roscore(port, dir.path()); }
  // Waits for the session's end, which must be its closing line; its output.
  std::string finish_completed() {
    const int status = run.wait(std::chrono::seconds(400));
    const auto out = vita::test::run_command("cat " + shell_quote((dir / "vita.out").string())).out;
    INFO(out);
    REQUIRE(status == 0);
    CHECK(vita::test::read_json(only_session(dir) / "session.json")["end_reason"] == "completed");
    return out;
  }
};

}  // namespace

TEST_CASE("qtrobot: a whole session's lines reach the robot as emotion, gesture, then talkText, in order",
          "[ros][qtrobot][session]") {
  TempDir dir;
  const int port = free_port();
  auto core = start_roscore(port, dir.path());
  auto fake = start_fake(VITA_SOURCE_DIR, dir.path(), {"--ms-per-char", "3"});
  const auto r = vita::test::run_command("timeout -s KILL 300 " + vita_run_command(dir));
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto session = only_session(dir);
  CHECK(vita::test::read_json(session / "session.json")["end_reason"] == "completed");

  const auto log = json_lines(dir / "fake.jsonl");
  // speech/config from the robot file, and the gesture list, at start.
  const auto config = with(log, "call", "speech_config");
  REQUIRE(config.size() == 1);
  CHECK(config[0]["language"] == "en-US");
  CHECK(with(log, "call", "gesture_list").size() == 1);

  // Every line: its emotion and gesture arrive after the previous line was said, and before
  // this line's talkText has answered; the talkText calls come one at a time.
  const auto emotions = speak_file_table("emotions");
  const auto gestures = speak_file_table("gestures");
  std::vector<json> lines;
  for (const auto& t : vita::test::turns_of(session))
    if (t.contains("line") && t["line"].is_object()) lines.push_back(t["line"]);  // the closing turn has none
  REQUIRE(lines.size() >= 5);
  const auto talks_done = [&] {
    std::vector<json> done;
    for (const auto& e : with(log, "call", "talkText"))
      if (e["phase"] == "done") done.push_back(e);
    return done;
  }();
  CHECK(with(log, "call", "say").empty());
  for (const auto& line : lines) {
    const std::string text = line["text"];
    INFO(text);
    std::size_t i = 0;
    while (i < talks_done.size() && talks_done[i]["message"] != text) ++i;
    REQUIRE(i < talks_done.size());
    const double after = i == 0 ? 0.0 : talks_done[i - 1]["t"].get<double>();
    const double before = talks_done[i]["t"];
    const auto arrived = [&](const std::string& topic, const std::string& data) {
      for (const auto& e : with(log, "topic", topic))
        if (e["data"] == data && e["t"].get<double>() >= after && e["t"].get<double>() <= before) return true;
      return false;
    };
    CHECK(arrived("emotion", emotions.at(line["emotion"])));
    CHECK(arrived("gesture", gestures.at(line["gesture"])));
  }
  // The greeting is the first line: happy, waving.
  const auto first_emotion = with(log, "topic", "emotion");
  REQUIRE(!first_emotion.empty());
  CHECK(first_emotion[0]["data"] == emotions.at("happy"));
  CHECK(with(log, "topic", "gesture")[0]["data"] == gestures.at("wave"));
  // Nothing went wrong, so the record holds no status event.
  CHECK(status_labels(session).empty());
}

TEST_CASE("qtrobot: a mapped gesture the robot does not have is a warning at start, kept in the record",
          "[ros][qtrobot][session]") {
  TempDir dir;
  const int port = free_port();
  auto core = start_roscore(port, dir.path());
  // The robot's list lacks QT/show_right (the speak file's "explain").
  auto fake = start_fake(VITA_SOURCE_DIR, dir.path(),
                         {"--ms-per-char", "1", "--gestures", "QT/hi,QT/bye,QT/nod,QT/yes,QT/happy,QT/sad,QT/neutral"});
  const auto r = vita::test::run_command("timeout -s KILL 300 " + vita_run_command(dir));
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("QT/show_right") && Contains("gesture_list"));
  const auto labels = status_labels(only_session(dir));
  CHECK(std::count(labels.begin(), labels.end(), "gesture_unknown") == 1);
}

TEST_CASE("qtrobot: no ROS master at start is a clear error naming the URI, within master_wait_s",
          "[ros][qtrobot][session]") {
  TempDir dir;
  const int port = free_port();  // nothing listens there
  set_ros_env(port);
  const auto r =
      vita::test::run_command("timeout -s KILL 120 " + vita_run_command(dir, "--set robot.master_wait_s=1.5"));
  INFO(r.out);
  CHECK(r.status != 0);
  CHECK(r.status != 137);  // ended by itself, not by the guard
  CHECK_THAT(r.out, Contains("no ROS master answers at http://127.0.0.1:" + std::to_string(port)) &&
                        Contains("waited 1.5 s") && Contains("master_uri"));
}

TEST_CASE("qtrobot: roscore killed and restarted mid-session: the session holds, completes, and the record says so",
          "[ros][qtrobot][session]") {
  TempDir dir;
  SessionUnderWay session(dir);
  // The third line under way, the master goes with all of roscore.
  session.wait_for_talk_entries(6);
  session.core.stop(SIGKILL);
  std::this_thread::sleep_for(std::chrono::seconds(3));  // several watchdog rounds without a master
  session.restart_roscore();
  const std::string out = session.finish_completed();
  INFO(out);
  const auto record = only_session(dir);
  const auto labels = status_labels(record);
  CHECK(std::count(labels.begin(), labels.end(), "ros_master_lost") >= 1);
  CHECK(std::count(labels.begin(), labels.end(), "ros_master_back") >= 1);
  // Every decided line was said by the robot (none lost to the restart).
  const auto talks = session.talk_entries();
  for (const auto& t : vita::test::turns_of(record)) {
    if (!t.contains("line") || !t["line"].is_object()) continue;
    bool said = false;
    for (const auto& e : talks) said = said || (e["phase"] == "done" && e["message"] == t["line"]["text"]);
    CHECK(said);
  }
}

TEST_CASE("qtrobot: the robot's node killed mid-line and started again: the line is held, said, and the record says so",
          "[ros][qtrobot][session]") {
  TempDir dir;
  SessionUnderWay session(dir);
  // Kill the robot while it says the second line, and start another after a pause.
  session.wait_for_talk_entries(3);
  const std::string cut_line = session.talk_entries()[2]["message"];
  session.robot.stop(SIGKILL);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  auto second = start_fake(VITA_SOURCE_DIR, dir.path(), {"--ms-per-char", "40"}, "fake2");
  const std::string out = session.finish_completed();
  INFO(out);
  const auto record = only_session(dir);
  const auto labels = status_labels(record);
  CHECK(std::count(labels.begin(), labels.end(), "robot_unavailable") >= 1);
  CHECK(std::count(labels.begin(), labels.end(), "robot_back") >= 1);
  // The line cut off is said again, in full, by the robot that came back, which says the rest.
  const auto again = session.talk_entries("fake2.jsonl");
  REQUIRE(!again.empty());
  CHECK(again[0]["message"] == cut_line);
  bool said_in_full = false;
  for (const auto& e : again) said_in_full = said_in_full || (e["phase"] == "done" && e["message"] == cut_line);
  CHECK(said_in_full);
  CHECK_THAT(out, Contains("is not answering") && Contains("answers again"));
}

TEST_CASE("qtrobot: roscore and the robot both restarted mid-session: the new robot gets the emotions and the lines",
          "[ros][qtrobot][session]") {
  TempDir dir;
  SessionUnderWay session(dir);
  session.wait_for_talk_entries(4);
  // A robot rebooted: its master and its nodes are new, and know nothing of VITA's node.
  session.robot.stop(SIGKILL);
  session.core.stop(SIGKILL);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  session.restart_roscore();
  auto second = start_fake(VITA_SOURCE_DIR, dir.path(), {"--ms-per-char", "40"}, "fake2");
  const std::string out = session.finish_completed();
  INFO(out);
  // The new robot's subscribers found VITA's publishers only because they were registered
  // with the new master again: every line it said came with its emotion (but the line cut off,
  // whose emotion went to the robot before).
  const auto log = json_lines(dir / "fake2.jsonl");
  std::size_t done = 0;
  for (const auto& e : session.talk_entries("fake2.jsonl")) done += e["phase"] == "done";
  CHECK(done >= 2);
  CHECK(with(log, "topic", "emotion").size() >= done - 1);
  CHECK(!with(log, "topic", "gesture").empty());
}

TEST_CASE(
    "qtrobot: the fake with a roscore of its own, as the swap test starts peers: the session gets its address by --set",
    "[ros][qtrobot][session]") {
  TempDir dir;
  // No master in the environment: the address comes from the port file alone.
  ::unsetenv("ROS_MASTER_URI");
  ::unsetenv("ROS_IP");
  auto fake = start_fake(VITA_SOURCE_DIR, dir.path(), {"--roscore", "--ms-per-char", "1"});
  std::ifstream port_file(dir / "fake.port");
  std::string uri;
  std::getline(port_file, uri);
  REQUIRE(uri.rfind("http://127.0.0.1:", 0) == 0);
  const auto r = vita::test::run_command(
      "timeout -s KILL 300 " + vita_run_command(dir, "--set " + shell_quote("robot.master_uri=\"" + uri + "\"") +
                                                         " --set robot.ros_ip=127.0.0.1"));
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK(vita::test::read_json(only_session(dir) / "session.json")["end_reason"] == "completed");
  CHECK(!with(json_lines(dir / "fake.jsonl"), "call", "talkText").empty());
  // Stopping the fake stops its roscore too: nothing answers at the URI afterwards.
  fake.stop(SIGTERM);
  const int port = std::stoi(uri.substr(uri.rfind(':') + 1));
  bool still_open = true;
  for (int i = 0; i < 200 && still_open; ++i) {
    still_open = port_open(port);
    if (still_open) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  CHECK(!still_open);
}
