// The parsed pipeline file, after includes are merged and --set overrides applied, before
// it is checked against plugin contracts. Every element remembers where it was written.
//
// File format (docs/pipeline-format.md has the full reference):
//
//   include = ["../robots/console.toml"]       # relative to this file; merged first
//
//   [pipeline]
//   name = "demo"
//   tick_hz = 10                                 # behaviour-tree tick rate
//   plugin_paths = ["../../build/lib/vita/plugins"]
//   transport = "inproc"                         # inproc | ipc | tcp
//   tcp_host = "127.0.0.1"
//   on_failure = "stop"                          # stop | continue
//   stop_deadline_ms = 2000
//   log_level = "info"
//   records = "records"                          # where sessions write; default ./records
//   models = "models"                            # per-coachee models; default ./models
//
//   [blackboard]                                 # initial tree memory
//   week = 1
//
//   [[node]]
//   id = "stats"
//   plugin = "detector.text_stats"
//   log_level = "debug"
//   params = { min_words = 2 }
//   inputs = { text = "script/text" }            # port = "node_id/port"
//   # or with queue settings:
//   inputs = { text = { from = "script/text", queue = 4, policy = "block" } }
//   calls = { decide = "policy/decide" }         # called service = "node_id/service"
//
//   [tree]
//   root = "main"
//   [tree.nodes.main]
//   type = "Sequence"
//   children = ["greet", { type = "Wait", ms = 100 }]
#pragma once

#include <vita/core/diagnostics.hpp>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace vita::core {

enum class Transport { inproc, ipc, tcp };
enum class QueuePolicy { drop_oldest, block };
enum class FailurePolicy { stop, continue_running };

struct InputSpec {
  std::string port;       // the consuming node's input port
  std::string from_node;  // producer node id ("tree" for the behaviour tree's outputs)
  std::string from_port;
  std::size_t queue_size = 16;
  QueuePolicy policy = QueuePolicy::drop_oldest;
  SourceLoc loc;
};

struct CallSpec {
  std::string service;     // the calling node's `calls` entry
  std::string to_node;     // the node offering it
  std::string to_service;  // the offered service's name
  SourceLoc loc;
};

struct ParamValue {
  nlohmann::json value;
  SourceLoc loc;
  std::filesystem::path base_dir;  // directory of the file that set it (for `path` params)
};

struct NodeSpec {
  std::string id;
  std::string plugin;
  std::map<std::string, ParamValue> params;  // as written; defaults are added by validation
  std::vector<InputSpec> inputs;
  std::vector<CallSpec> calls;
  std::string log_level;  // empty: the pipeline's
  SourceLoc loc;          // the [[node]] header
  SourceLoc plugin_loc;   // the plugin = ... value
};

// One behaviour-tree node. Children are other TreeNodeSpecs (named ones are resolved into
// the tree by id when the tree is built; inline ones carry their own args).
struct TreeNodeSpec {
  std::string id;                                  // name in [tree.nodes], or "<parent>[i]" for an inline child
  std::string type;                                // Sequence, Publish, ... or a plugin leaf type
  nlohmann::json args = nlohmann::json::object();  // every key except type/children/child
  std::vector<std::string> children;               // ids in TreeSpec::nodes
  SourceLoc loc;
  std::map<std::string, SourceLoc> arg_locs;
};

struct TreeSpec {
  bool present = false;
  std::string root;
  std::map<std::string, TreeNodeSpec> nodes;  // named and inline nodes, by id
  SourceLoc loc;
};

struct PipelineSpec {
  std::filesystem::path file;                // the top-level file
  std::vector<std::filesystem::path> files;  // every file read, includes first
  std::string name = "pipeline";
  double tick_hz = 10.0;
  std::vector<std::filesystem::path> plugin_paths;  // absolute
  Transport transport = Transport::inproc;
  std::string tcp_host = "127.0.0.1";
  FailurePolicy on_failure = FailurePolicy::stop;
  int stop_deadline_ms = 2000;
  std::string log_level = "info";
  std::vector<std::string> leaf_plugins;  // plugins loaded only for their tree leaf types
  // Where sessions write (absolute): what a `path` parameter starting with {records} or
  // {models} names. By default records/ and models/ of the working directory when the spec
  // is made, the one place that is the lab's whichever pipeline of the source tree it runs.
  std::filesystem::path records_dir = std::filesystem::current_path() / "records";
  std::filesystem::path models_dir = std::filesystem::current_path() / "models";
  nlohmann::json blackboard = nlohmann::json::object();
  std::map<std::string, SourceLoc> blackboard_locs;
  std::vector<NodeSpec> nodes;
  TreeSpec tree;

  const NodeSpec* find_node(const std::string& id) const;
};

std::string_view to_string(Transport t);
std::string_view to_string(QueuePolicy p);

}  // namespace vita::core
