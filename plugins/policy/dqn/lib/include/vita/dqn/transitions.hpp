// Logged transitions for offline training: CSV or session-record JSON lines
// (both described in docs/policy-model-format.md).
#pragma once

#include <vita/dqn/agent.hpp>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita::dqn {

// Bad training data; the message reads "FILE:LINE: what".
class DataError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Dataset {
  std::vector<Transition> transitions;
  int state_dim = 0;
  std::size_t skipped = 0;  // JSONL lines that are not turns, or forced repairs
};

// CSV when the name ends in .csv, JSON lines for .jsonl/.ndjson; otherwise the first
// non-blank character decides ('{' = JSON lines). `actions` bounds the action index.
Dataset load_transitions(const std::filesystem::path& file, int actions = 3);
Dataset load_csv(const std::filesystem::path& file, int actions = 3);
Dataset load_jsonl(const std::filesystem::path& file, int actions = 3);

}  // namespace vita::dqn
