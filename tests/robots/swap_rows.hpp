// The swap test's rows: one per robot's speak file, and how to run one session through it
// with `vita run` (real plugins, real processes), with its fake peer when it has one.
#pragma once

#include <vita_test/peer.hpp>
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace vita::test::robots {

namespace fs = std::filesystem;
using nlohmann::json;

// One robot. A row's strings may hold `{source}` (the source tree) and `{build}` (the build
// tree); `set` may hold `{peer}`, what the peer wrote to its port file (a port or a URI).
struct Row {
  std::string name;
  std::string speak;              // the speak file (configs/robots/speak/<name>.toml), from the source tree
  std::vector<std::string> set;   // --set overrides for the run, e.g. "robot.url=http://127.0.0.1:{peer}"
  std::vector<std::string> peer;  // the fake peer's command, started with --port-file FILE; empty: none
  // Each robot line, in order, is a string value of a call in the peer's log (the text it
  // was asked to say). False for a peer whose log holds the text in another form.
  bool peer_logs_text = true;
};

inline std::string expanded(std::string s) {
  for (const auto& [from, to] :
       {std::pair<std::string, std::string>{"{source}", VITA_SOURCE_DIR}, {"{build}", VITA_BINARY_DIR}})
    for (auto at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
      s.replace(at, from.size(), to);
  return s;
}

// What the record says the robot said, and what the session made of the answers.
struct Said {
  // robot/spoken as the robot reported it, in order: {kind, text}, and error when it had one
  // (the rest, such as a speaker's file and seconds, is the robot's own).
  std::vector<json> lines;
  // turns.jsonl without the host's clock readings and without the robot's own report of the
  // line (`spoken`, whose text and kind are in `lines`).
  std::vector<json> turns;
  json session;  // session.json
  std::vector<json> peer_calls;
  std::string out;  // vita run's output
  int status = -1;
};

// The session every row runs: the shipped session parts, the generic policy (its choices
// follow the measured state, so a robot that changed the coachee's timing would change the
// lines), the template language, the offline safety screen, the simulated coachee's listen
// half and the row's speak file; robot/spoken also goes into the record (events.jsonl).
inline fs::path write_session(const TempDir& dir, const fs::path& speak) {
  const fs::path configs = fs::path(VITA_SOURCE_DIR) / "configs";
  std::string includes;
  for (const fs::path& f : {configs / "parts" / "session-nodes.toml", configs / "parts" / "session-tree.toml",
                            configs / "policies" / "generic.toml", configs / "language" / "template.toml",
                            configs / "safety" / "local.toml", configs / "robots" / "listen" / "simulated.toml", speak})
    includes += (includes.empty() ? "" : ",\n  ") + json(f.string()).dump();
  return dir.write("session.toml",
                   "include = [\n  " + includes +
                       ",\n]\n\n[pipeline]\nname = \"swap\"\nlog_level = \"warn\"\ntick_hz = 1000\n\n"
                       "[wire.session]\nlog = { from = \"robot/spoken\", queue = 256, policy = \"block\" }\n");
}

inline Said run_row(const Row& row, const TempDir& dir, int seed, const std::string& persona) {
  std::optional<Peer> peer;
  std::vector<std::string> set = row.set;
  if (!row.peer.empty()) {
    std::vector<std::string> argv;
    for (const auto& a : row.peer) argv.push_back(expanded(a));
    fs::create_directories(dir.path() / "peer");
    peer.emplace(argv, dir.path() / "peer");
    for (auto& s : set)
      for (auto at = s.find("{peer}"); at != std::string::npos; at = s.find("{peer}"))
        s.replace(at, 6, peer->address());
  }
  const fs::path session = write_session(dir, expanded(row.speak));
  std::string command = "env VITA_PLUGIN_PATH=" + shell_quote(VITA_TEST_PLUGIN_DIR) + " timeout 120 " +
                        shell_quote(VITA_EXE) + " run " + shell_quote(session.string()) +
                        " --coachee swap --week 1 --records " + shell_quote((dir.path() / "records").string()) +
                        " --set session.clock=inputs --set coachee.seed=" + std::to_string(seed) +
                        " --set coachee.persona=" + persona;
  for (const auto& s : set) command += " --set " + shell_quote(expanded(s));
  Said said;
  const CommandResult r = run_command(command + " </dev/null");
  said.out = r.out;
  said.status = r.status;
  if (peer) {
    peer->kill();
    said.peer_calls = peer->calls();
  }
  const fs::path coachee = dir.path() / "records" / "swap";
  if (!fs::is_directory(coachee)) return said;
  for (const auto& record : fs::directory_iterator(coachee)) {
    said.session = read_json(record.path() / "session.json");
    for (const auto& e : read_json_lines(record.path() / "events.jsonl"))
      if (e.value("source", "") == "robot/spoken") {
        const json& data = e.at("body").at("data");
        json line = {{"kind", data.value("kind", "")}, {"text", data.value("text", "")}};
        if (data.contains("error")) line["error"] = data["error"];
        said.lines.push_back(line);
      }
    for (auto t : turns_of(record.path())) {
      t.erase("spoken");
      said.turns.push_back(measured(t));
    }
  }
  return said;
}

// Whether every robot line's text is, in order, a string in some call of the peer's log.
inline bool peer_heard_in_order(const std::vector<json>& calls, const std::vector<json>& lines, std::string& missing) {
  std::size_t next = 0;
  auto holds = [](const json& v, const std::string& text, const auto& self) -> bool {
    if (v.is_string()) return v.get<std::string>().find(text) != std::string::npos;
    if (v.is_structured())
      for (const auto& x : v)
        if (self(x, text, self)) return true;
    return false;
  };
  for (const auto& call : calls)
    if (next < lines.size() && holds(call, lines[next].at("text").get<std::string>(), holds)) ++next;
  if (next < lines.size()) missing = lines[next].at("text").get<std::string>();
  return next == lines.size();
}

}  // namespace vita::test::robots
