// Behaviour-tree leaf types that a plugin adds to the built-in ones.
//
// A leaf never blocks: tick() returns running until its work is done, and the tree calls
// halt() when a running leaf is cancelled (a Timeout expired, a Parallel finished, ...).
#pragma once

#include <vita/contract.hpp>

#include <chrono>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace spdlog {
class logger;
}

namespace vita {

enum class Status { idle, running, success, failure };
std::string_view to_string(Status status);

// Shared key/value memory of one tree; values are JSON.
class Blackboard {
 public:
  virtual ~Blackboard() = default;
  virtual const nlohmann::json* find(std::string_view key) const = 0;
  virtual void set(std::string_view key, nlohmann::json value) = 0;
  virtual void erase(std::string_view key) = 0;

  nlohmann::json get(std::string_view key, nlohmann::json fallback = nullptr) const {
    const nlohmann::json* v = find(key);
    return v ? *v : fallback;
  }
  bool has(std::string_view key) const { return find(key) != nullptr; }
};

class LeafContext {
 public:
  virtual ~LeafContext() = default;
  virtual Blackboard& blackboard() = 0;
  virtual spdlog::logger& log() = 0;
  virtual std::chrono::steady_clock::time_point now() const = 0;
};

class TreeLeaf {
 public:
  virtual ~TreeLeaf() = default;
  virtual Status tick(LeafContext& ctx) = 0;
  virtual void halt(LeafContext& ctx) { (void)ctx; }
};

struct LeafType {
  std::string name;  // the `type` written in the tree, e.g. "CountWords"
  std::string summary;
  std::vector<ParamSpec> params;
  std::unique_ptr<TreeLeaf> (*create)(const Params& params) = nullptr;
};

}  // namespace vita
