// Sessions through a QTrobot speak file with `vita run`, for the tests of tests/ros/: the
// session files, the speak file, a coachee who types the answers, and what the record and the
// fake robot's log say afterwards.
#pragma once

#include <vita_test/records.hpp>
#include <vita_test/ros_peers.hpp>

#include <toml++/toml.h>
#include <catch2/catch.hpp>

#include <map>
#include <string>
#include <vector>

namespace ros_test {

inline const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";

// The session files, `speak` (a speak file under configs/, or an absolute path), a coachee who types the answers
// (stdin), and `more` (TOML appended: a test's own nodes).
inline fs::path write_pipeline(const vita::test::TempDir& dir, const std::string& speak = "robots/speak/qtrobot.toml",
                               const std::string& more = "") {
  std::string p = "include = [";
  for (const std::string f : {"parts/session-nodes.toml", "parts/session-tree.toml", "policies/scripted.toml",
                              speak.c_str(), "language/template.toml", "safety/local.toml"})
    p += "\"" + (kConfigs / f).string() + "\", ";
  p += "]\n[pipeline]\nname = \"qtrobot-session\"\nlog_level = \"warn\"\n\n"
       "[[node]]\nid = \"coachee\"\nplugin = \"sensor.console\"\nparams = { stop_at_eof = false }\n"
       "inputs = { spoken = \"robot/spoken\" }\n" +
       more;
  return dir.write("session.toml", p);
}

// `vita run` of `pipeline` (write_pipeline's default when empty) for coachee Q01, week 1, the
// eight answers on stdin, the records in the test's folder, and `extra` options.
inline std::string vita_run_command(const vita::test::TempDir& dir, const std::string& extra = "",
                                    fs::path pipeline = {}) {
  using vita::test::shell_quote;
  if (pipeline.empty()) pipeline = write_pipeline(dir);
  const auto answers = dir.write("answers.txt", vita::test::kEightAnswers);
  return "env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " + shell_quote(pipeline.string()) +
         " --coachee Q01 --week 1 --set " +
         shell_quote("session.records=\"" + (dir.path() / "records").string() + "\"") + " " + extra + " < " +
         shell_quote(answers.string());
}

inline fs::path only_session(const vita::test::TempDir& dir) {
  std::vector<fs::path> found;
  for (const auto& e : fs::directory_iterator(dir.path() / "records" / "Q01")) found.push_back(e.path());
  REQUIRE(found.size() == 1);
  return found[0];
}

// A speak file's VITA name -> QT name tables (`key`: emotions or gestures), as it maps them.
inline std::map<std::string, std::string> speak_file_table(const std::string& key,
                                                           const std::string& speak = "qtrobot.toml") {
  const auto file = toml::parse_file((kConfigs / "robots" / "speak" / speak).string());
  std::map<std::string, std::string> out;
  const auto* nodes = file["node"].as_array();
  REQUIRE(nodes);
  for (const auto& n : *nodes) {
    const auto* table = n.as_table()->at_path("params." + key).as_table();
    if (!table) continue;
    for (const auto& [k, v] : *table) out[std::string(k.str())] = v.value_or(std::string());
  }
  REQUIRE(!out.empty());
  return out;
}

inline std::vector<json> with(const std::vector<json>& log, const std::string& key, const std::string& value) {
  std::vector<json> out;
  for (const auto& e : log)
    if (e.value(key, std::string()) == value) out.push_back(e);
  return out;
}

// events.jsonl's status events of the robot (the session's `log` input), by label.
inline std::vector<std::string> status_labels(const fs::path& session) {
  std::vector<std::string> labels;
  for (const auto& e : json_lines(session / "events.jsonl")) {
    const std::string text = e.dump();
    for (const char* label : {"ros_master_lost", "ros_master_back", "robot_unavailable", "robot_back",
                              "gesture_unknown", "audio_play_failed", "no_audio"})
      if (text.find(std::string("\"") + label + "\"") != std::string::npos) labels.push_back(label);
  }
  return labels;
}

}  // namespace ros_test
