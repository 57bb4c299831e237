// Runs a validated pipeline: instantiates and configures the nodes, wires their ZeroMQ
// sockets, runs each node on its own thread and ticks the behaviour tree at tick_hz.
//
// Start order is downstream first (consumers and called services before the nodes that feed
// or call them), so nothing is published before its consumers listen; stop order is the
// reverse. A stopping node first handles every message already sent to it: each producer
// ends its streams with an end-of-stream marker before its consumers are stopped.
#pragma once

#include <vita/core/pipeline_spec.hpp>
#include <vita/core/validator.hpp>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace spdlog::sinks {
class sink;
}

namespace vita::core {

struct RuntimeOptions {
  // Take the stop signals, SIGINT, SIGTERM and SIGHUP (signals.hpp), in start() and wait()
  // (the CLI). They must be blocked in every thread: start() blocks them, and ignores SIGPIPE,
  // for the threads it starts, and the CLI blocks them first thing in main. One taken before
  // the tree starts makes start() throw Interrupted; one taken later ends the run with
  // RunOutcome::signal, in every runtime of the process.
  bool handle_signals = false;
  // Where node and core loggers write; stderr when null.
  std::shared_ptr<spdlog::sinks::sink> log_sink;
  // How long start() waits for every subscription to reach its publisher.
  std::chrono::milliseconds connect_timeout{5000};
};

enum class RunOutcome { tree_success, tree_failure, stop_requested, signal, node_failed };
std::string_view to_string(RunOutcome outcome);
// The CLI's exit code for an outcome (documented in `vita --help`).
int exit_code(RunOutcome outcome);

struct InputStats {
  std::string node;
  std::string port;
  std::string from;
  std::uint64_t received = 0;
  std::uint64_t dropped = 0;
};

struct NodeState {
  std::string id;
  bool failed = false;
  std::string error;
};

class Runtime {
 public:
  Runtime(PipelineSpec spec, ValidationResult validated, RuntimeOptions options = {});
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  // Creates, configures, connects and starts everything. Throws core::Error naming the node,
  // its plugin file and the reason when a node cannot be created, configured or started.
  void start();
  // Blocks until the tree finishes, a node asks to stop, a node fails (on_failure = stop)
  // or, with handle_signals, a stop signal arrives. Then stops everything.
  RunOutcome wait();
  // Asks wait() to return (thread-safe).
  void request_stop(const std::string& reason);
  // Orderly stop within the pipeline's stop_deadline_ms; idempotent.
  void stop();

  std::string stop_reason() const;
  // True when a node's thread was still running at the stop deadline; abandoned_nodes() names
  // them (the tree is "tree"). The thread keeps what it uses (its node, the plugin library,
  // its sockets and their context, its logger), so the Runtime may be destroyed and the
  // process go on; running_node_threads() says whether such a thread still runs.
  bool abandoned_threads() const;
  std::vector<std::string> abandoned_nodes() const;
  // The tree's blackboard as the run left it, once stop() has returned (wait() stops);
  // empty without a tree, or when the tree's thread was abandoned.
  nlohmann::json final_blackboard() const;
  std::vector<InputStats> input_stats() const;
  std::vector<NodeState> node_states() const;
  // Lateness of every tree tick against its scheduled time, in microseconds.
  std::vector<double> tick_lateness_us() const;
  // With transport = "tcp": how many connections from outside the pipeline its sockets have
  // refused (peers without the run's CurveZMQ keys); also logged, as a warning, at stop.
  std::uint64_t refused_connections() const;
  // Endpoint each output ("node/port") is bound to, for monitors on ipc/tcp.
  std::vector<std::pair<std::string, std::string>> output_endpoints() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// Node and tree threads still running in this process, of any runtime: once every Runtime
// has stopped, those of abandoned nodes. A program should not return from main while one
// runs: exit() would destroy static objects, its plugin's among them, under it; std::_Exit,
// after flushing, ends the process without that.
int running_node_threads();

}  // namespace vita::core
