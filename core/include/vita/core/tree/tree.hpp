// The behaviour tree: declared in the pipeline file's [tree], ticked by the scheduler at
// tick_hz. Built-in node types (docs/behaviour-tree.md):
//   controls:   Sequence, Fallback, Parallel(success_threshold, failure_threshold)
//   decorators: Repeat(count), Retry(count), Timeout(ms), Inverter, ForceSuccess, ForceFailure
//   conditions: Condition(key, op, value)
//   actions:    Publish(topic, message, body), WaitMessage(topic, timeout_ms, store, match),
//               CallService(service, message, body, deadline_ms, store), SetBlackboard(key,
//               value, op), Wait(ms), Log(text), AlwaysSuccess, AlwaysFailure
// plus leaf types that plugins register (vita/tree_leaf.hpp). No leaf blocks a tick: work
// that takes time returns RUNNING, and halting a RUNNING branch cancels it.
#pragma once

#include <vita/core/pipeline_spec.hpp>
#include <vita/message.hpp>
#include <vita/node.hpp>
#include <vita/tree_leaf.hpp>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace spdlog {
class logger;
}

namespace vita::core::bt {

// What the tree needs from the bus. The runtime implements it over ZeroMQ; tests use an
// in-memory one. All calls happen on the tree's thread.
class TreeIO {
 public:
  virtual ~TreeIO() = default;
  // Publishes on the tree's output `topic` (wired by nodes as "tree/<topic>").
  virtual void publish(const std::string& topic, Message message) = 0;
  // The oldest message received from `source` ("node_id/port") not yet taken, if any.
  virtual std::optional<Message> take(const std::string& source) = 0;
  // Drops every message received from `source` so far.
  virtual void discard(const std::string& source) = 0;
  // Starts a call of `service` ("node_id/service"); returns an id for reply()/cancel().
  virtual std::uint64_t call(const std::string& service, Message request, std::chrono::milliseconds deadline) = 0;
  // The result once it is known (a reply, a remote error or the deadline passing).
  virtual std::optional<CallResult> reply(std::uint64_t call_id) = 0;
  virtual void cancel(std::uint64_t call_id) = 0;
};

// A leaf type from a plugin, with the data folder of the library that provides it (what its
// leaves get as Params::data_dir()).
struct PluginLeafType {
  PluginLeafType(const LeafType* leaf_type = nullptr, std::filesystem::path library_data_dir = {})
      : type(leaf_type), data_dir(std::move(library_data_dir)) {}
  const LeafType* type;
  std::filesystem::path data_dir;
};

// Leaf types from plugins, by name.
using LeafRegistry = std::map<std::string, PluginLeafType>;

// What a tree reads and writes, so the validator can check it against the pipeline's nodes.
struct TreeRequirements {
  std::map<std::string, std::string> outputs;  // topic -> message type
  std::map<std::string, SourceLoc> output_locs;
  std::map<std::string, SourceLoc> subscriptions;  // "node/port" -> where first used
  struct ServiceUse {
    std::string service;  // "node/service"
    std::string request_type;
    SourceLoc loc;
  };
  std::vector<ServiceUse> services;
  // Every CallService and SetBlackboard reachable from the root, in the order written, so the
  // validator can follow the values a request can carry: literals in the body, and "{key}"
  // references through what the tree writes to `key` (SetBlackboard values, stored replies).
  struct Call {
    std::string node_id;
    std::string service;  // "node/service"
    nlohmann::json body;  // as written, "{key}" references unresolved
    std::string store;    // the blackboard key of the reply; "" when not kept
    SourceLoc loc;        // the node's `service`
  };
  std::vector<Call> calls;
  struct Write {
    std::string node_id;
    std::string key;
    std::string op;  // set, add, append, erase
    nlohmann::json value;
    SourceLoc loc;  // the node's `value`, else the node
  };
  std::vector<Write> writes;
};

// How deep and how big a built tree may be. Ticking, halting and building recurse once per
// level; a named node used under several parents is built once per use, so a few lines of
// TOML sharing nodes level by level would ask for 2^40 nodes. Shipped trees are under 15
// levels and 200 nodes.
constexpr std::size_t kMaxTreeDepth = 100;
constexpr std::size_t kMaxTreeNodes = 10000;

// Checks node types, arguments (against each type's parameter specs), child references,
// cycles, arity, and the depth and size of the tree built from the root. Fills
// `requirements` when given. With the blackboard the tree starts from (the pipeline's
// [blackboard] after --set), an argument that names a key of it ("{key}") is checked as that
// key's value too, where a node's kind says what its value must be (WaitMessage's timeout_ms).
Diagnostics check_tree(const TreeSpec& spec, const LeafRegistry& leaves, TreeRequirements* requirements,
                       const nlohmann::json* initial_blackboard = nullptr);

struct StatusChange {
  std::string node_id;
  std::string type;
  Status from;
  Status to;
  std::uint64_t tick;
};

class TreeNode;

class Tree {
 public:
  ~Tree();
  // Builds a checked tree; throws core::Error if check_tree() would report errors.
  static std::unique_ptr<Tree> build(const TreeSpec& spec, const LeafRegistry& leaves, TreeIO& io,
                                     std::shared_ptr<spdlog::logger> log,
                                     nlohmann::json initial_blackboard = nlohmann::json::object());

  // One tick of the root; returns the root's status.
  Status tick();
  // Halts every RUNNING node (cancelling waits and calls); the tree can be ticked again.
  void halt();

  Status status() const;
  std::uint64_t ticks() const;
  Blackboard& blackboard();
  const Blackboard& blackboard() const;
  // Every blackboard entry as one JSON object (a copy, for what a run leaves behind).
  nlohmann::json blackboard_values() const;
  void on_status_change(std::function<void(const StatusChange&)> callback);

  // Sources the tree waits on; the runtime subscribes to them before the first tick.
  std::vector<std::string> subscriptions() const;

  struct Impl;

 private:
  explicit Tree(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vita::core::bt
