// Logged transitions for offline training: CSV, explicit-transition JSON lines, and the
// session records utility.session writes (all described in docs/policy-model-format.md).
#pragma once

#include <vita_dqn/agent.hpp>

#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita::dqn {

// Bad training data; the message reads "FILE:LINE: what" (or "FILE: what").
class DataError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Dataset {
  std::vector<Transition> transitions;
  int state_dim = 0;
  std::size_t skipped = 0;  // JSONL lines that are not turns, or explicit forced-repair lines
  // State values outside the dialogue state's bounds (dialogue_state_bounds), clipped to them
  // when read; the first one as "FILE: state[5] (speech duration (s)) 73000 clipped to 120".
  std::size_t clipped = 0;
  std::string clipped_example;

  // Filled when the data are session-record turns.
  std::size_t sessions = 0;
  std::size_t turns = 0;
  std::size_t terminal_sessions = 0;               // sessions whose last transition is terminal (done)
  std::size_t repairs = 0;                         // forced repairs, which give no transition (no Q output)
  std::map<std::string, std::size_t> end_reasons;  // session.json's end_reason ("interrupted": none) -> sessions
  // What was read past, as "FILE:LINE: why": a last line cut off by a crash (vita::record).
  std::vector<std::string> warnings;

  // Adds `other` (read from `source`); the state sizes must agree, else DataError.
  void append(Dataset&& other, const std::string& source);
};

// CSV when the name ends in .csv, JSON lines for .jsonl/.ndjson; otherwise the first
// non-blank character decides ('{' = JSON lines). `actions` bounds the action index.
Dataset load_transitions(const std::filesystem::path& file, int actions = 3);
Dataset load_csv(const std::filesystem::path& file, int actions = 3);
// JSON lines: explicit transitions when the first turn line has a `next_state`, else the
// turns of session records (load_session_turns).
Dataset load_jsonl(const std::filesystem::path& file, int actions = 3);

// The turns of session records, one per line as utility.session writes turns.jsonl: each
// line holds the state observed at that turn, the action decided then (absent on the last
// answer) and the reward of the previous turn's action. Consecutive turns of a session are
// paired into (s_t, a_t, r_{t+1}, s_{t+1}); a pair is terminal when the session's last line
// is a turn without a decision (the last answer, which closed the policy's episode). Forced
// repairs give no transition. A `turn` of 0 after other lines starts another session
// (concatenated records), unless a session.json lies next to the file, which makes it one
// record; a record without an end reason counts as "interrupted". Sessions are never paired
// with each other. A torn last line (a crash while it was written) is left out, with a warning.
Dataset load_session_turns(const std::filesystem::path& file, int actions = 3);
// A session record directory: session.json and turns.jsonl.
Dataset load_session_record(const std::filesystem::path& dir, int actions = 3);

}  // namespace vita::dqn
