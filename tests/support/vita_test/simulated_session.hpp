// The shipped simulated session (configs/robots/simulated.toml's two halves with the session
// parts) with a test robot in place of its console robot, for tests of what a lab's own robot
// does to `vita simulate`.
#pragma once

#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <stdexcept>
#include <string>

namespace vita::test {

inline void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (auto at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
}

// A TOML string of a path.
inline std::string toml_path(const std::filesystem::path& p) { return nlohmann::json(p.string()).dump(); }

// Writes `<name>-robot.toml` (the shipped robot file's speak and listen halves in one file,
// its robot's plugin `robot_plugin`, its relative paths made absolute, then `edit`ed) and
// `session.toml` (the session parts with it, tick_hz 1000) into `dir`; returns session.toml.
inline std::filesystem::path write_session_with_robot(const TempDir& dir, const std::string& robot_plugin,
                                                      const std::string& name,
                                                      const std::function<void(std::string&)>& edit = {}) {
  const std::filesystem::path configs = std::filesystem::path(VITA_SOURCE_DIR) / "configs";
  std::string robot;
  for (const char* half : {"speak", "listen"}) {
    std::ifstream in(configs / "robots" / half / "simulated.toml");
    robot.append(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    robot += "\n";
  }
  const std::string console = "plugin = \"actuator.console\"\nparams = { stream = \"none\" }\n";
  if (robot.find(console) == std::string::npos)
    throw std::runtime_error("configs/robots/speak/simulated.toml no longer has its console robot");
  replace_all(robot, console, "plugin = \"" + robot_plugin + "\"\n");
  replace_all(robot, "\"../../", "\"" + configs.string() + "/");
  if (edit) edit(robot);
  dir.write(name + "-robot.toml", robot);
  return dir.write("session.toml", "include = [" + toml_path(configs / "parts" / "session-nodes.toml") + ", " +
                                       toml_path(configs / "parts" / "session-tree.toml") + ", " +
                                       toml_path(configs / "language" / "template.toml") + ", " +
                                       toml_path(configs / "safety" / "local.toml") + ", \"" + name +
                                       "-robot.toml\"]\n\n[pipeline]\nname = \"" + name +
                                       "-robot-session\"\nlog_level = \"warn\"\ntick_hz = 1000\n");
}

}  // namespace vita::test
