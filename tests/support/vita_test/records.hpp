// Reading what sessions leave behind (session.json, turns.jsonl, summaries), and the
// answers tests type into whole sessions.
#pragma once

#include <vita/session_record.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita::test {

inline nlohmann::json read_json(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("cannot read " + file.string());
  return nlohmann::json::parse(in);
}

// One JSON value per line of a JSON-lines file, read as every reader of records reads them:
// a last line cut off by a crash is left out, with a warning on stderr.
inline std::vector<nlohmann::json> read_json_lines(const std::filesystem::path& file) {
  const auto read = vita::record::read_json_lines(file);
  if (!read.torn.empty()) std::cerr << "warning: " << read.torn << "\n";
  std::vector<nlohmann::json> lines;
  for (const auto& line : read.lines) lines.push_back(line.value);
  return lines;
}

// The turn lines of one session record directory.
inline std::vector<nlohmann::json> turns_of(const std::filesystem::path& record) {
  return read_json_lines(record / "turns.jsonl");
}

// What a session's record says about the coachee, the policy and the robot: everything but the
// host's clock readings (when a line was written, how long each call took), which differ
// from run to run.
inline nlohmann::json measured(nlohmann::json j) {
  if (j.is_object()) {
    j.erase("t_wall_ns");
    j.erase("latency_ms");
  }
  if (j.is_structured())
    for (auto& value : j) value = measured(value);
  return j;
}

// Eight answers for a whole session of the default study (8 coachee turns).
inline const std::string kEightAnswers =
    "I went for a long walk by the river with my sister on Sunday.\n"
    "It was sunny and we talked for hours about our childhood.\n"
    "I felt calm and really happy.\n"
    "My colleague brought me coffee on Monday.\n"
    "We laughed a lot at lunch.\n"
    "I finished a painting I had started months ago.\n"
    "I am proud of it.\n"
    "Thank you, this was nice.\n";

}  // namespace vita::test
