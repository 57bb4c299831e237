// What a plugin author needs to test a node without a pipeline: a Context that records what
// the node does, its parameters checked and defaulted as the host does, and one call that runs
// a node over a list of input messages in the host's order. Link vita::testing.
//
//   vita::testing::RecordingContext ctx(MyNode::contract());
//   auto out = vita::testing::run_node<MyNode>({{"threshold", 0.5}}, {{"text", text.to_message()}}, ctx);
//   CHECK(ctx.on<vita::msg::Event>("mentions").size() == 1);
//
// Single-threaded, like a node's own thread on the host: nothing here is called from another.
#pragma once

#include <vita/contract.hpp>
#include <vita/message.hpp>
#include <vita/node.hpp>

#include <spdlog/common.h>

#include <chrono>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <stop_token>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace vita::testing {

// Messages on named ports, in order: a node's inputs or what it published.
using PortMessages = std::vector<std::pair<std::string, Message>>;

// A Context that keeps everything a node does with it. Given the node's contract it also
// refuses what the host refuses: publishing on an undeclared output, calling an undeclared
// service, a timer period that is not positive. Without one, every port and service goes.
class RecordingContext : public Context {
 public:
  struct LogLine {
    spdlog::level::level_enum level;
    std::string text;  // the message alone, without time or logger name
  };
  struct Timer {
    int id;
    std::chrono::nanoseconds period;
    bool active;  // false once cancelled
  };
  struct Call {
    std::string service;
    Message request;
    bool sync;  // call_sync, or call with a handler
  };
  using Answer = std::function<CallResult(std::string_view service, const Message& request)>;

  explicit RecordingContext(std::string node_id = "under_test");
  explicit RecordingContext(const Contract& contract, std::string node_id = "under_test");
  ~RecordingContext() override;
  // Movable, so that a helper can return the context of a run; never copied, since a copy's
  // held calls would reply twice.
  RecordingContext(RecordingContext&&);
  RecordingContext& operator=(RecordingContext&&);

  // Context
  const std::string& node_id() const override { return id_; }
  spdlog::logger& log() override { return *logger_; }
  void publish(std::string_view port, Message message) override;
  int add_timer(std::chrono::nanoseconds period) override;
  void cancel_timer(int timer_id) override;
  void call(std::string_view service, Message request, std::chrono::milliseconds deadline,
            ReplyHandler on_reply) override;
  CallResult call_sync(std::string_view service, Message request, std::chrono::milliseconds deadline) override;
  void request_stop(std::string reason) override { stop_requests.push_back(std::move(reason)); }
  std::string stop_reason() const override { return stop_reason_; }
  std::stop_token stop_token() const override { return stop_source_.get_token(); }

  // ---- what the node did ----
  PortMessages published;                  // every publish, in order
  std::vector<std::string> stop_requests;  // every request_stop reason, in order
  std::vector<Call> calls;                 // every service call, in order
  std::vector<Timer> timers;               // every timer added, cancelled ones included

  // What was published on `port`, as messages or decoded (msg::Event, msg::Record, ...).
  template <typename Decoded = Message>
  std::vector<Decoded> on(std::string_view port) const {
    std::vector<Decoded> out;
    for (const auto& [p, m] : published) {
      if (p != port) continue;
      if constexpr (std::is_same_v<Decoded, Message>) out.push_back(m);
      else out.push_back(Decoded::from_message(m));
    }
    return out;
  }
  std::vector<std::string> called_services() const;
  // Every line logged through log(), at any level (the logger records from trace up).
  std::vector<LogLine> log_lines() const;
  std::string logs() const;  // the lines' texts, one per line
  // Also writes every line at `level` or above to `sink` (a tool's stderr, a test's stream),
  // formatted by the sink's own pattern; the recording keeps every line as before. Call it
  // before the node starts: spdlog's list of sinks is not guarded.
  void forward_logs(spdlog::sink_ptr sink, spdlog::level::level_enum level);

  // Called for every publish as it happens, after it is recorded.
  std::function<void(const std::string& port, const Message& message)> on_publish;

  // ---- what the test does ----
  // Answers service calls. call_sync gets its result at once; a call with a handler is held,
  // as on the host, whose handler runs later on the node's thread and never inside call(),
  // until the test replies. Unset, a call gets not_connected, as an unwired optional call.
  Answer answer;
  std::size_t held_calls() const { return held_.size(); }
  const Call& next_held_call() const;
  // Runs the oldest held call's handler with `result`, or with answer()'s result.
  void reply_next(CallResult result);
  void reply_next();
  // Replies to every held call with answer(), handlers that call again included; returns
  // how many replied.
  std::size_t reply_all();
  // Replies `cancelled` to every held call, as the host does when the node's loop ends.
  void cancel_held();

  // Runs node.on_timer for timer `timer_id`, as the host does when it is due; throws
  // std::invalid_argument for a timer never added or already cancelled.
  void fire_timer(Node& node, int timer_id);
  // The ids of the timers still active.
  std::vector<int> active_timers() const;

  // As the host: stop_reason() is what a node's stop() reads, and begin_stop() requests the
  // stop token (stopping() becomes true), which the host does before any node's stop().
  void set_stop_reason(std::string reason) { stop_reason_ = std::move(reason); }
  void begin_stop() { stop_source_.request_stop(); }

  // The contract given at construction, or null.
  const Contract* contract() const { return contract_ ? &*contract_ : nullptr; }

 private:
  struct Held {
    std::size_t call;  // index into calls
    ReplyHandler handler;
  };
  void check_call(std::string_view service) const;
  CallResult answer_for(const Call& call) const;

  std::string id_;
  std::optional<Contract> contract_;
  class Sink;
  std::shared_ptr<Sink> sink_;
  std::shared_ptr<spdlog::logger> logger_;
  std::deque<Held> held_;
  int next_timer_id_ = 1;
  std::string stop_reason_;
  std::stop_source stop_source_;
};

// The Params the host would give a node of `contract` for `values` (a JSON object, as the
// pipeline file's [node.params]): defaults filled in, every value checked as the host checks
// it (resolve_params). Throws ConfigError naming every refused parameter. Relative paths stay
// as written (the host resolves them against the pipeline file's folder). `data_dir` is what
// Params::data_dir() returns, as the host sets it to the plugin's installed data folder.
Params configure_with_defaults(const Contract& contract, const nlohmann::json& values = nlohmann::json::object(),
                               std::filesystem::path data_dir = {});

// Runs `node` as the host does: configure(params), start, on_message for each input in order,
// then begin_stop(), cancel_held() and stop(). Held service calls are answered with ctx.answer
// after every callback before stop() (drive a node by hand, with reply_next, to choose when).
// Given a contract, an input port it does not declare is refused (std::invalid_argument), as
// the host's validator refuses the wiring. Returns what the node published during the run.
PortMessages run_node(Node& node, const Params& params, const PortMessages& inputs, RecordingContext& ctx);
PortMessages run_node(Node& node, const Params& params, const PortMessages& inputs);

// The same for a node class with `static Contract contract()`, as VITA_PLUGIN takes it: a new
// node, configured with configure_with_defaults(NodeClass::contract(), params).
template <typename NodeClass>
PortMessages run_node(const nlohmann::json& params, const PortMessages& inputs, RecordingContext& ctx) {
  NodeClass node;
  return run_node(node, configure_with_defaults(NodeClass::contract(), params), inputs, ctx);
}
template <typename NodeClass>
PortMessages run_node(const nlohmann::json& params, const PortMessages& inputs) {
  RecordingContext ctx(NodeClass::contract());
  return run_node<NodeClass>(params, inputs, ctx);
}

}  // namespace vita::testing
