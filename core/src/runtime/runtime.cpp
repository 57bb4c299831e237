#include <vita/abi.hpp>
#include <vita/core/runtime.hpp>
#include <vita/core/signals.hpp>

#include "runtime/endpoints.hpp"
#include "runtime/runners.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <set>

namespace vita::core {

std::string_view to_string(RunOutcome outcome) {
  switch (outcome) {
    case RunOutcome::tree_success: return "tree succeeded";
    case RunOutcome::tree_failure: return "tree failed";
    case RunOutcome::stop_requested: return "stop requested";
    case RunOutcome::signal: return "signal";
    case RunOutcome::node_failed: return "node failed";
  }
  return "unknown";
}

int exit_code(RunOutcome outcome) {
  switch (outcome) {
    case RunOutcome::tree_success:
    case RunOutcome::stop_requested:
    case RunOutcome::signal: return 0;
    case RunOutcome::tree_failure: return 3;
    case RunOutcome::node_failed: return 4;
  }
  return 4;
}

using rt::Clock;

namespace {
nlohmann::json describe_run(const PipelineSpec& spec) {
  std::uint64_t hash = 1469598103934665603ull;  // FNV-1a 64 over every file's bytes, in order
  nlohmann::json files = nlohmann::json::array();
  for (const auto& file : spec.files) {
    std::ifstream in(file, std::ios::binary);
    for (char c; in.get(c);) hash = (hash ^ static_cast<unsigned char>(c)) * 1099511628211ull;
    hash = (hash ^ 0xff) * 1099511628211ull;  // a file boundary, so moved bytes change the hash
    files.push_back(file.string());
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(hash));
  return {{"version", VITA_SDK_VERSION},
          {"pipeline", spec.name},
          {"file", spec.file.string()},
          {"files", files},
          {"config_hash", std::string("fnv1a64:") + hex}};
}
}  // namespace

// How the run ends, shared by the runtime and every runner: a runner abandoned at the stop
// deadline keeps it, so that its thread can still report after the Runtime is gone.
class RunState final : public rt::RunnerEvents {
 public:
  RunState(FailurePolicy on_failure, std::shared_ptr<spdlog::logger> log)
      : on_failure_(on_failure), log_(std::move(log)) {}

  // Set once, before any runner starts: nodes by index, then the tree.
  void set_participants(std::vector<std::weak_ptr<const rt::Runner>> participants) {
    participants_ = std::move(participants);
  }

  void finish_with(RunOutcome o, const std::string& why) {
    {
      std::lock_guard lock(mutex_);
      if (done_) return;
      done_ = true;
      outcome_ = o;
      reason_ = why;
    }
    // A node blocked in a call of its own learns it now, while the runtime's thread is still
    // on its way to stop(): the sooner it returns, the sooner its runner sees the stop.
    stop_source_.request_stop();
    done_cv_.notify_all();
  }
  // The pipeline begins to stop (also when stop() comes without an outcome: a failed start, a
  // Runtime destroyed while running). Thread-safe; only the first call counts.
  void begin_stop() { stop_source_.request_stop(); }
  bool done() const {
    std::lock_guard lock(mutex_);
    return done_;
  }
  void wait_done() const {
    std::unique_lock lock(mutex_);
    done_cv_.wait(lock, [&] { return done_; });
  }
  RunOutcome outcome() const {
    std::lock_guard lock(mutex_);
    return outcome_;
  }
  std::string reason() const {
    std::lock_guard lock(mutex_);
    return reason_;
  }

  // RunnerEvents
  void node_failed(const std::string& node_id, const std::string& error) override {
    if (on_failure_ == FailurePolicy::stop) finish_with(RunOutcome::node_failed, error);
    else log_->warn("node '{}' failed; on_failure = continue keeps the pipeline running", node_id);
  }
  void stop_requested(const std::string& by, const std::string& why) override {
    finish_with(RunOutcome::stop_requested, by + ": " + why);
  }
  void tree_finished(Status status) override {
    finish_with(status == Status::success ? RunOutcome::tree_success : RunOutcome::tree_failure,
                std::string("behaviour tree returned ") + std::string(to_string(status)));
  }
  std::string stop_reason() const override {
    std::lock_guard lock(mutex_);
    if (!done_) return "";
    return std::string(to_string(outcome_)) + (reason_.empty() ? "" : ": " + reason_);
  }
  std::stop_token stop_token() const override { return stop_source_.get_token(); }
  bool participant_finished(int index) const override {
    if (index < 0 || static_cast<std::size_t>(index) >= participants_.size()) return true;
    const auto runner = participants_[static_cast<std::size_t>(index)].lock();
    return !runner || runner->finished();
  }

 private:
  const FailurePolicy on_failure_;
  const std::shared_ptr<spdlog::logger> log_;
  std::vector<std::weak_ptr<const rt::Runner>> participants_;
  mutable std::mutex mutex_;
  mutable std::condition_variable done_cv_;
  bool done_ = false;
  RunOutcome outcome_ = RunOutcome::stop_requested;
  std::string reason_;
  std::stop_source stop_source_;
};

// The run's ZeroMQ context and, with tcp, the guard of its sockets. The runners share it
// (runners.hpp), so it goes with the last of them, abandoned ones included: the guard stops
// only once no socket it guards is left (a CURVE server whose ZAP handler is gone admits
// anyone), then the context closes.
struct BusContext {
  zmq::context_t context{1};
  std::unique_ptr<rt::BusGuard> guard;
  ~BusContext() {
    if (guard) guard->stop();
    guard.reset();
    context.close();
  }
};

struct Runtime::Impl {
  PipelineSpec spec;
  ValidationResult validated;
  RuntimeOptions options;
  std::shared_ptr<spdlog::sinks::sink> sink;
  std::shared_ptr<spdlog::logger> log;
  std::shared_ptr<RunState> state;

  // Shared with the runners (see runners.hpp): an abandoned one keeps what it uses. With tcp
  // it is the context of a BusContext, which holds the guard as well.
  std::shared_ptr<zmq::context_t> context;
  rt::BusGuard* bus_guard = nullptr;  // tcp only; owned by the BusContext, valid while `context` is held
  std::unique_ptr<rt::Endpoints> endpoints;
  std::vector<std::shared_ptr<rt::NodeRunner>> nodes;  // index = participant index
  std::shared_ptr<rt::TreeRunner> tree;                // index = nodes.size()
  std::vector<int> start_order;                        // node indices, downstream first
  std::vector<std::pair<std::string, std::string>> endpoints_by_output;

  bool started = false;
  bool stopped = false;
  std::vector<std::string> abandoned;  // ids of runners whose threads missed the stop deadline
  std::uint64_t refused_connections = 0;

  std::vector<InputStats> final_stats;
  std::vector<NodeState> final_states;
  std::vector<double> final_lateness;
  nlohmann::json final_blackboard = nlohmann::json::object();

  Impl(PipelineSpec s, ValidationResult v, RuntimeOptions o)
      : spec(std::move(s)), validated(std::move(v)), options(std::move(o)) {
    sink = options.log_sink ? options.log_sink : std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
    log = make_logger("vita", "");
    state = std::make_shared<RunState>(spec.on_failure, log);
  }

  std::shared_ptr<spdlog::logger> make_logger(const std::string& name, const std::string& level) {
    // Not registered globally: several runtimes may live in one process (tests).
    auto logger = std::make_shared<spdlog::logger>(name, sink);
    logger->set_pattern("[%H:%M:%S.%e] [%n] [%^%l%$] %v");
    logger->set_level(spdlog::level::from_str(level.empty() ? spec.log_level : level));
    logger->flush_on(spdlog::level::warn);
    return logger;
  }

  // With handle_signals, a stop signal taken before the pipeline runs ends start().
  void refuse_if_signalled() const {
    if (!options.handle_signals) return;
    if (const int sig = take_stop_signal()) throw Interrupted(sig);
  }
  // Asks `r` to stop and waits up to `timeout`; a runner that does not end is abandoned (its
  // thread keeps it and all it uses; see runners.hpp).
  bool stop_runner(rt::Runner& r, std::chrono::milliseconds timeout) {
    r.post_stop();
    if (r.join_within(timeout)) return true;
    abandoned.push_back(r.id());
    log->error("node '{}' did not stop within the stop deadline of {} ms; abandoned, its thread still runs", r.id(),
               spec.stop_deadline_ms);
    return false;
  }

  int tree_index() const { return static_cast<int>(nodes.size()); }
  int index_of(const std::string& node_id) const {
    if (node_id == "tree") return tree_index();
    for (std::size_t i = 0; i < nodes.size(); ++i)
      if (nodes[i]->id() == node_id) return static_cast<int>(i);
    return -1;
  }
  rt::Runner* runner(int index) {
    if (index == tree_index()) return tree.get();
    return index >= 0 && static_cast<std::size_t>(index) < nodes.size() ? nodes[index].get() : nullptr;
  }

  void report_refused() {
    if (!bus_guard) return;
    refused_connections = bus_guard->refused();
    if (refused_connections > 0)
      log->warn("bus: refused {} connection attempts from outside the pipeline to its tcp sockets",
                refused_connections);
    log->flush();
  }

  void create_nodes();
  void create_sockets();
  void wait_for_subscribers();
  void compute_start_order();
  void connect_control(rt::Runner& r);
};

void Runtime::Impl::create_nodes() {
  std::vector<std::string> errors;
  int index = 0;
  for (const NodeSpec& node_spec : spec.nodes) {
    auto it = validated.nodes.find(node_spec.id);
    if (it == validated.nodes.end()) {
      errors.push_back("node '" + node_spec.id + "' was not validated");
      continue;
    }
    const ResolvedNode& resolved = it->second;
    const std::string where =
        "node '" + node_spec.id + "' (plugin " + node_spec.plugin + ", " + resolved.library->path().string() + ")";
    try {
      std::shared_ptr<Node> node = resolved.library->create_node();
      try {
        node->configure(resolved.params);
      } catch (const ConfigError& e) {
        throw Error(where + ": configure failed for parameter '" + e.key() + "': " + e.what());
      } catch (const std::exception& e) {
        throw Error(where + ": configure failed: " + e.what());
      } catch (...) {
        throw Error(where + ": configure failed with a non-standard exception");
      }
      nodes.push_back(std::make_shared<rt::NodeRunner>(node_spec.id, index++,
                                                       make_logger(node_spec.id, node_spec.log_level), state, context,
                                                       std::move(node), resolved.library));
    } catch (const Error& e) {
      errors.push_back(e.what());
    } catch (const std::exception& e) {
      errors.push_back(where + ": " + e.what());
    }
  }
  if (!errors.empty()) {
    std::string all;
    for (const auto& e : errors) all += (all.empty() ? "" : "\n") + e;
    throw Error(all);
  }
}

void Runtime::Impl::create_sockets() {
  zmq::context_t& ctx = *context;
  // Who consumes each output, and with which policy.
  std::map<std::string, std::pair<int, int>> consumers;  // "node/port" -> (drop, block) count
  for (const NodeSpec& n : spec.nodes)
    for (const InputSpec& in : n.inputs) {
      auto& c = consumers[in.from_node + "/" + in.from_port];
      (in.policy == QueuePolicy::block ? c.second : c.first)++;
    }
  const auto tree_sources = validated.tree_requirements.subscriptions;
  for (const auto& [source, loc] : tree_sources) consumers[source].first++;

  auto make_output = [&](rt::Runner& owner, const std::string& port) {
    rt::OutputPort out;
    out.port = port;
    out.source = owner.id() + "/" + port;
    out.in_process = spec.transport == Transport::inproc;
    const auto& c = consumers[out.source];
    out.pub = zmq::socket_t(ctx, zmq::socket_type::xpub);
    out.pub.set(zmq::sockopt::xpub_verbose, 1);  // count every subscriber, not every topic
    out.pub.set(zmq::sockopt::sndhwm, 1000);
    out.pub.set(zmq::sockopt::linger, 0);
    out.endpoint = endpoints->bind(out.pub, owner.id(), port);
    out.expected_subscribers = c.first;
    if (c.second > 0) {
      out.pub_block.emplace(ctx, zmq::socket_type::xpub);
      out.pub_block->set(zmq::sockopt::xpub_verbose, 1);
      out.pub_block->set(zmq::sockopt::xpub_nodrop, 1);
      out.pub_block->set(zmq::sockopt::sndhwm, 1);
      out.pub_block->set(zmq::sockopt::linger, 0);
      out.endpoint_block = endpoints->bind(*out.pub_block, owner.id(), port + ".block");
      out.expected_block_subscribers = c.second;
    }
    endpoints_by_output.emplace_back(out.source, out.endpoint);
    owner.ports().outputs.push_back(std::move(out));
  };

  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const Contract& contract = validated.nodes.at(nodes[i]->id()).library->contract();
    for (const PortSpec& p : contract.outputs) make_output(*nodes[i], p.name);
    for (const ServiceSpec& s : contract.offers) {
      rt::ServicePort svc;
      svc.service = s.name;
      svc.router = zmq::socket_t(ctx, zmq::socket_type::router);
      svc.router.set(zmq::sockopt::linger, 0);
      svc.endpoint = endpoints->bind(svc.router, nodes[i]->id(), "svc." + s.name);
      nodes[i]->ports().services.push_back(std::move(svc));
    }
  }
  if (tree)
    for (const auto& [topic, type] : validated.tree_outputs) make_output(*tree, topic);

  auto find_output = [&](const std::string& node_id, const std::string& port) -> rt::OutputPort* {
    rt::Runner* r = runner(index_of(node_id));
    return r ? r->ports().find_output(port) : nullptr;
  };
  auto find_service = [&](const std::string& node_id, const std::string& service) -> rt::ServicePort* {
    rt::Runner* r = runner(index_of(node_id));
    if (!r) return nullptr;
    for (auto& s : r->ports().services)
      if (s.service == service) return &s;
    return nullptr;
  };
  auto make_input = [&](rt::Runner& owner, const std::string& port, const std::string& from_node,
                        const std::string& from_port, std::size_t capacity, QueuePolicy policy) {
    rt::OutputPort* out = find_output(from_node, from_port);
    if (!out) throw Error("node '" + owner.id() + "' input '" + port + "': no output " + from_node + "/" + from_port);
    rt::InputPort in;
    in.port = port;
    in.from = from_node + "/" + from_port;
    in.in_process = out->in_process;
    in.producer = index_of(from_node);
    in.policy = policy;
    in.capacity = capacity;
    in.sub = zmq::socket_t(ctx, zmq::socket_type::sub);
    in.sub.set(zmq::sockopt::linger, 0);
    in.sub.set(zmq::sockopt::rcvhwm, policy == QueuePolicy::block ? 1 : 1000);
    in.sub.set(zmq::sockopt::subscribe, "");
    endpoints->connect(in.sub, policy == QueuePolicy::block ? out->endpoint_block : out->endpoint);
    owner.ports().inputs.push_back(std::move(in));
  };

  for (std::size_t i = 0; i < nodes.size(); ++i) {
    const NodeSpec& n = *spec.find_node(nodes[i]->id());
    for (const InputSpec& in : n.inputs)
      make_input(*nodes[i], in.port, in.from_node, in.from_port, in.queue_size, in.policy);
    for (const CallSpec& call : n.calls) {
      rt::ServicePort* svc = find_service(call.to_node, call.to_service);
      if (!svc)
        throw Error("node '" + n.id + "' call '" + call.service + "': no service " + call.to_node + "/" +
                    call.to_service);
      rt::ClientPort client;
      client.name = call.service;
      client.target = call.to_node + "/" + call.to_service;
      client.dealer = zmq::socket_t(ctx, zmq::socket_type::dealer);
      client.dealer.set(zmq::sockopt::linger, 0);
      endpoints->connect(client.dealer, svc->endpoint);
      nodes[i]->ports().clients.push_back(std::move(client));
    }
  }
  if (tree) {
    for (const auto& [source, loc] : tree_sources) {
      const auto slash = source.find('/');
      make_input(*tree, source, source.substr(0, slash), source.substr(slash + 1), 1000, QueuePolicy::drop_oldest);
    }
    std::set<std::string> called;
    for (const auto& use : validated.tree_requirements.services) {
      if (!called.insert(use.service).second) continue;
      const auto slash = use.service.find('/');
      rt::ServicePort* svc = find_service(use.service.substr(0, slash), use.service.substr(slash + 1));
      if (!svc) throw Error("tree: no service " + use.service);
      rt::ClientPort client;
      client.name = use.service;
      client.target = use.service;
      client.dealer = zmq::socket_t(ctx, zmq::socket_type::dealer);
      client.dealer.set(zmq::sockopt::linger, 0);
      endpoints->connect(client.dealer, svc->endpoint);
      tree->ports().clients.push_back(std::move(client));
    }
  }
}

void Runtime::Impl::wait_for_subscribers() {
  // PUB/SUB drops what is published before a subscription arrives, so nothing starts until
  // every wired subscriber has reached its publisher.
  struct Waiting {
    zmq::socket_t* socket;
    int expected;
    int seen = 0;
    std::string what;
  };
  std::vector<Waiting> waiting;
  auto add = [&](rt::Runner& r) {
    for (auto& out : r.ports().outputs) {
      if (out.expected_subscribers > 0) waiting.push_back({&out.pub, out.expected_subscribers, 0, out.source});
      if (out.pub_block)
        waiting.push_back({&*out.pub_block, out.expected_block_subscribers, 0, out.source + " (block)"});
    }
  };
  for (auto& n : nodes) add(*n);
  if (tree) add(*tree);
  const auto deadline = Clock::now() + options.connect_timeout;
  while (true) {
    bool all = true;
    for (auto& w : waiting) {
      zmq::message_t m;
      while (w.socket->recv(m, zmq::recv_flags::dontwait))
        if (m.size() > 0 && static_cast<const unsigned char*>(m.data())[0] == 1) ++w.seen;
      if (w.seen < w.expected) all = false;
    }
    if (all) return;
    if (Clock::now() > deadline) {
      std::string missing;
      for (const auto& w : waiting)
        if (w.seen < w.expected)
          missing += (missing.empty() ? "" : ", ") + w.what + " (" + std::to_string(w.seen) + " of " +
                     std::to_string(w.expected) + ")";
      throw Error("subscribers did not connect within " + std::to_string(options.connect_timeout.count()) +
                  " ms: " + missing);
    }
    std::vector<zmq::pollitem_t> items;
    for (auto& w : waiting) items.push_back({w.socket->handle(), 0, ZMQ_POLLIN, 0});
    zmq::poll(items.data(), items.size(), std::chrono::milliseconds(10));
  }
}

void Runtime::Impl::compute_start_order() {
  // Edges upstream -> downstream: producer -> consumer, caller -> callee. Kahn's algorithm
  // gives upstream first; nodes left in a cycle follow in file order.
  const std::size_t n = nodes.size();
  std::vector<std::set<int>> downstream(n);
  std::vector<int> indegree(n, 0);
  auto edge = [&](int from, int to) {
    if (from < 0 || to < 0 || from == to || static_cast<std::size_t>(from) >= n || static_cast<std::size_t>(to) >= n)
      return;
    if (downstream[from].insert(to).second) ++indegree[to];
  };
  for (std::size_t i = 0; i < n; ++i) {
    const NodeSpec& ns = *spec.find_node(nodes[i]->id());
    for (const auto& in : ns.inputs) edge(index_of(in.from_node), static_cast<int>(i));
    for (const auto& c : ns.calls) edge(static_cast<int>(i), index_of(c.to_node));
  }
  std::vector<int> upstream_first;
  std::vector<bool> placed(n, false);
  std::vector<int> ready;
  for (std::size_t i = 0; i < n; ++i)
    if (indegree[i] == 0) ready.push_back(static_cast<int>(i));
  while (upstream_first.size() < n) {
    if (ready.empty()) {  // a cycle: take the first unplaced node in file order
      for (std::size_t i = 0; i < n; ++i)
        if (!placed[i]) {
          ready.push_back(static_cast<int>(i));
          break;
        }
    }
    std::sort(ready.begin(), ready.end());
    const int next = ready.front();
    ready.erase(ready.begin());
    if (placed[next]) continue;
    placed[next] = true;
    upstream_first.push_back(next);
    for (int d : downstream[next])
      if (--indegree[d] == 0 && !placed[d]) ready.push_back(d);
  }
  start_order.assign(upstream_first.rbegin(), upstream_first.rend());
}

void Runtime::Impl::connect_control(rt::Runner& r) {
  const std::string address = endpoints->control_address(std::to_string(r.index()));
  zmq::socket_t own(*context, zmq::socket_type::pair);
  own.set(zmq::sockopt::linger, 0);
  own.bind(address);
  zmq::socket_t peer(*context, zmq::socket_type::pair);
  peer.set(zmq::sockopt::linger, 0);
  peer.connect(address);
  r.set_control(std::move(own), std::move(peer));
}

Runtime::Runtime(PipelineSpec spec, ValidationResult validated, RuntimeOptions options)
    : impl_(std::make_unique<Impl>(std::move(spec), std::move(validated), std::move(options))) {}

Runtime::~Runtime() {
  try {
    stop();
  } catch (...) {
  }
}

void Runtime::start() {
  Impl& d = *impl_;
  if (d.started) throw Error("runtime already started");
  d.started = true;
  // Inherited by every thread started below; wait() takes them synchronously. The CLI has
  // blocked them already, first thing in main.
  if (d.options.handle_signals) block_stop_signals();
  d.refuse_if_signalled();
  const auto t0 = Clock::now();
  auto bus = std::make_shared<BusContext>();
  if (d.spec.transport == Transport::tcp) bus->guard = std::make_unique<rt::BusGuard>(bus->context, d.log);
  d.bus_guard = bus->guard.get();
  d.context = std::shared_ptr<zmq::context_t>(bus, &bus->context);
  d.endpoints = std::make_unique<rt::Endpoints>(d.spec.transport, d.spec.tcp_host, d.bus_guard);
  d.create_nodes();
  if (d.spec.tree.present)
    d.tree =
        std::make_shared<rt::TreeRunner>(d.tree_index(), d.make_logger("tree", ""), d.state, d.context, d.spec.tick_hz);
  std::vector<std::weak_ptr<const rt::Runner>> participants(d.nodes.begin(), d.nodes.end());
  if (d.tree) participants.push_back(d.tree);
  d.state->set_participants(std::move(participants));
  d.create_sockets();
  for (auto& n : d.nodes) d.connect_control(*n);
  if (d.tree) {
    d.connect_control(*d.tree);
    nlohmann::json blackboard = d.spec.blackboard;
    // What ran, for session records: the software version and the configuration's files
    // with one hash over their contents.
    if (!blackboard.contains("vita")) blackboard["vita"] = describe_run(d.spec);
    d.tree->set_tree(
        bt::Tree::build(d.spec.tree, d.validated.leaves, *d.tree, d.make_logger("tree", ""), std::move(blackboard)),
        d.validated.leaf_libraries);
  }
  d.refuse_if_signalled();
  d.wait_for_subscribers();
  d.compute_start_order();

  std::vector<int> launched;
  auto stop_launched = [&] {
    // What already runs stops in reverse, each within the stop deadline.
    d.state->begin_stop();
    for (auto it = launched.rbegin(); it != launched.rend(); ++it)
      d.stop_runner(*d.nodes[*it], std::chrono::milliseconds(d.spec.stop_deadline_ms));
    d.stopped = true;
  };
  for (int index : d.start_order) {
    auto& r = *d.nodes[index];
    auto started = r.launch();
    launched.push_back(index);
    try {
      started.get();
    } catch (const std::exception& e) {
      stop_launched();
      throw Error(e.what());
    }
  }
  try {
    d.refuse_if_signalled();
  } catch (const Interrupted&) {
    stop_launched();
    throw;
  }
  if (d.tree) d.tree->launch().get();
  d.log->debug("pipeline '{}' started: {} nodes in {:.1f} ms", d.spec.name, d.nodes.size(),
               std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
}

RunOutcome Runtime::wait() {
  Impl& d = *impl_;
  if (d.options.handle_signals) {
    // Whichever runtime of the process takes a stop signal, every one of them stops.
    while (!d.state->done())
      if (const int sig = take_stop_signal(std::chrono::milliseconds(50)))
        d.state->finish_with(RunOutcome::signal, signal_name(sig));
  } else {
    d.state->wait_done();
  }
  stop();
  return d.state->outcome();
}

void Runtime::request_stop(const std::string& reason) { impl_->state->finish_with(RunOutcome::stop_requested, reason); }

void Runtime::stop() {
  Impl& d = *impl_;
  if (!d.started || d.stopped) return;
  d.stopped = true;
  d.state->begin_stop();  // before any runner is asked to stop, so none waits in a call of its own
  std::vector<rt::Runner*> order;
  if (d.tree) order.push_back(d.tree.get());
  for (auto it = d.start_order.rbegin(); it != d.start_order.rend(); ++it) order.push_back(d.nodes[*it].get());
  // Each runner gets the whole deadline from its own stop request: with one deadline shared by
  // all, a node that hangs used it up, and the nodes asked after it were abandoned for the
  // hang of another (a session node, 1 ms after a stuck robot, under ASan).
  for (rt::Runner* r : order) d.stop_runner(*r, std::chrono::milliseconds(d.spec.stop_deadline_ms));
  for (auto& n : d.nodes) {
    // An abandoned runner's thread still runs: its counters are not ours to read.
    if (!n->finished()) {
      d.final_states.push_back(
          {n->id(), true,
           "did not stop within the stop deadline of " + std::to_string(d.spec.stop_deadline_ms) + " ms; abandoned"});
      continue;
    }
    for (const auto& in : n->ports().inputs) {
      d.final_stats.push_back({n->id(), in.port, in.from, in.received, in.dropped});
      if (in.dropped > 0)
        d.log->warn("node '{}' input '{}' (from {}): {} of {} messages dropped", n->id(), in.port, in.from, in.dropped,
                    in.received + in.dropped);
    }
    d.final_states.push_back({n->id(), n->failed(), n->error()});
  }
  d.log->flush();
  if (d.tree && d.tree->finished()) {
    d.final_lateness = d.tree->lateness_us();
    d.final_blackboard = d.tree->blackboard_values();
  }
  // A runner still running keeps itself, its sockets and the context alive (runners.hpp);
  // the rest goes now, the context with the last socket.
  d.nodes.clear();
  d.tree.reset();
  // Counted until now. An abandoned runner keeps the BusContext, so its sockets stay guarded
  // until it ends.
  d.report_refused();
  d.bus_guard = nullptr;
  d.context.reset();
}

std::string Runtime::stop_reason() const { return impl_->state->reason(); }

bool Runtime::abandoned_threads() const { return !impl_->abandoned.empty(); }
std::vector<std::string> Runtime::abandoned_nodes() const { return impl_->abandoned; }

int running_node_threads() { return rt::running_threads(); }

std::uint64_t Runtime::refused_connections() const {
  const Impl& d = *impl_;
  return d.bus_guard ? d.bus_guard->refused() : d.refused_connections;
}

nlohmann::json Runtime::final_blackboard() const { return impl_->final_blackboard; }

std::vector<InputStats> Runtime::input_stats() const { return impl_->final_stats; }
std::vector<NodeState> Runtime::node_states() const { return impl_->final_states; }

std::vector<double> Runtime::tick_lateness_us() const {
  return impl_->tree ? impl_->tree->lateness_us() : impl_->final_lateness;
}

std::vector<std::pair<std::string, std::string>> Runtime::output_endpoints() const {
  return impl_->endpoints_by_output;
}

}  // namespace vita::core
