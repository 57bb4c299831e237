// Reading a session record (docs/session-protocol.md, "The session record"): the JSON-lines
// files utility.session writes (turns.jsonl, events.jsonl) and how a session ended. Shared
// by every reader (vita export, vita train-policy, vita simulate, the tests) so that they
// agree on what a crash or a full disk can leave behind.
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita::record {

// A record file that cannot be read; the message reads "FILE:LINE: what" or "FILE: what".
class ReadError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct JsonLine {
  std::size_t number = 0;  // from 1, as editors count
  nlohmann::json value;
};

struct JsonLines {
  std::vector<JsonLine> lines;  // every line holding a JSON value, in order; blank lines are passed over
  // "FILE:LINE: ..." when the last line was cut off (a crash or a full disk while it was
  // written) and left out; empty otherwise. Readers print it as a warning.
  std::string torn;
};

// Each line of a JSON-lines file is written whole, with its line end, in one write; a write
// that fails is taken back. So only the last line can be cut off, by a crash or by a writer
// that does not take a failed write back: a last line without its line end that is not JSON
// is left out and reported in `torn`. Any other line that is not JSON is a ReadError naming
// file and line, and so is a file that cannot be read.
JsonLines read_json_lines(const std::filesystem::path& file);

// What session.json says of how the session ended: its `end_reason`, or kInterrupted when
// it has none. utility.session writes the end reason when the session ends, however it ends,
// so a record without one is of a session whose process died (kill -9, power loss) or whose
// disk was too full to take the end.
inline constexpr const char* kInterrupted = "interrupted";
std::string end_reason(const nlohmann::json& meta);

// session.json as a JSON object; ReadError naming the file if it is not one.
nlohmann::json read_meta(const std::filesystem::path& file);

}  // namespace vita::record
