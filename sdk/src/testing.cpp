#include <vita/testing.hpp>

#include <spdlog/logger.h>
#include <spdlog/sinks/base_sink.h>

#include <mutex>
#include <stdexcept>

namespace vita::testing {

// Keeps each message as logged, without the pattern's time and logger name, so that a test
// reads what the node wrote. A node logs from its own thread only, but spdlog's sinks may be
// flushed from elsewhere, so the lines are guarded.
class RecordingContext::Sink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::vector<LogLine> lines() {
    std::lock_guard lock(mutex_);
    return lines_;
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    lines_.push_back({msg.level, std::string(msg.payload.begin(), msg.payload.end())});
  }
  void flush_() override {}

 private:
  std::vector<LogLine> lines_;
};

RecordingContext::RecordingContext(std::string node_id)
    : id_(std::move(node_id)), sink_(std::make_shared<Sink>()), logger_(std::make_shared<spdlog::logger>(id_, sink_)) {
  logger_->set_level(spdlog::level::trace);
}

RecordingContext::RecordingContext(const Contract& contract, std::string node_id)
    : RecordingContext(std::move(node_id)) {
  contract_ = contract;
}

RecordingContext::~RecordingContext() = default;
RecordingContext::RecordingContext(RecordingContext&&) = default;
RecordingContext& RecordingContext::operator=(RecordingContext&&) = default;

void RecordingContext::publish(std::string_view port, Message message) {
  // The host's words (NodeRunner::publish), so that a test sees the error a pipeline would.
  if (contract_ && !contract_->find_output(port))
    throw std::invalid_argument("node '" + id_ + "' has no output port '" + std::string(port) + "'");
  published.emplace_back(std::string(port), std::move(message));
  if (on_publish) on_publish(published.back().first, published.back().second);
}

int RecordingContext::add_timer(std::chrono::nanoseconds period) {
  if (period <= std::chrono::nanoseconds::zero()) throw std::invalid_argument("timer period must be positive");
  timers.push_back({next_timer_id_, period, true});
  return next_timer_id_++;
}

void RecordingContext::cancel_timer(int timer_id) {
  for (auto& t : timers)
    if (t.id == timer_id) t.active = false;
}

std::vector<int> RecordingContext::active_timers() const {
  std::vector<int> ids;
  for (const auto& t : timers)
    if (t.active) ids.push_back(t.id);
  return ids;
}

void RecordingContext::fire_timer(Node& node, int timer_id) {
  for (const auto& t : timers)
    if (t.id == timer_id && t.active) return node.on_timer(*this, timer_id);
  throw std::invalid_argument("node '" + id_ + "' has no active timer " + std::to_string(timer_id));
}

void RecordingContext::check_call(std::string_view service) const {
  if (contract_ && !contract_->find_call(service))
    throw std::invalid_argument("node '" + id_ + "' does not declare a call to '" + std::string(service) + "'");
}

CallResult RecordingContext::answer_for(const Call& c) const {
  if (answer) return answer(c.service, c.request);
  return {CallResult::Status::not_connected, {}, "service '" + c.service + "' is not wired"};
}

void RecordingContext::call(std::string_view service, Message request, std::chrono::milliseconds,
                            ReplyHandler on_reply) {
  check_call(service);
  calls.push_back({std::string(service), std::move(request), false});
  held_.push_back({calls.size() - 1, std::move(on_reply)});
}

CallResult RecordingContext::call_sync(std::string_view service, Message request, std::chrono::milliseconds) {
  check_call(service);
  calls.push_back({std::string(service), std::move(request), true});
  return answer_for(calls.back());
}

std::vector<std::string> RecordingContext::called_services() const {
  std::vector<std::string> out;
  for (const auto& c : calls) out.push_back(c.service);
  return out;
}

const RecordingContext::Call& RecordingContext::next_held_call() const {
  if (held_.empty()) throw std::logic_error("node '" + id_ + "' has no call waiting for a reply");
  return calls[held_.front().call];
}

void RecordingContext::reply_next(CallResult result) {
  if (held_.empty()) throw std::logic_error("node '" + id_ + "' has no call waiting for a reply");
  Held h = std::move(held_.front());
  held_.pop_front();
  h.handler(std::move(result));
}

void RecordingContext::reply_next() { reply_next(answer_for(next_held_call())); }

std::size_t RecordingContext::reply_all() {
  std::size_t n = 0;
  for (; !held_.empty(); ++n) reply_next();
  return n;
}

void RecordingContext::cancel_held() {
  while (!held_.empty()) reply_next({CallResult::Status::cancelled, {}, "pipeline stopping"});
}

std::vector<RecordingContext::LogLine> RecordingContext::log_lines() const { return sink_->lines(); }

std::string RecordingContext::logs() const {
  std::string out;
  for (const auto& l : sink_->lines()) out += l.text + "\n";
  return out;
}

void RecordingContext::forward_logs(spdlog::sink_ptr sink, spdlog::level::level_enum level) {
  sink->set_level(level);
  logger_->sinks().push_back(std::move(sink));
}

Params configure_with_defaults(const Contract& contract, const nlohmann::json& values, std::filesystem::path data_dir) {
  ResolvedParams r = resolve_params(contract, values, [](const ParamSpec&, const std::string& value, bool) {
    return std::filesystem::path(value).lexically_normal().string();
  });
  if (!r.ok()) {
    std::string all;
    for (const auto& e : r.errors) all += (all.empty() ? "" : "; ") + ("parameter '" + e.name + "': " + e.message);
    throw ConfigError(r.errors.front().name, "plugin '" + contract.name + "': " + all);
  }
  return Params(std::move(r.values), std::move(data_dir));
}

PortMessages run_node(Node& node, const Params& params, const PortMessages& inputs, RecordingContext& ctx) {
  const std::size_t first = ctx.published.size();
  node.configure(params);
  node.start(ctx);
  ctx.reply_all();
  for (const auto& [port, message] : inputs) {
    if (const Contract* c = ctx.contract(); c && !c->find_input(port))
      throw std::invalid_argument("plugin '" + c->name + "' has no input '" + port + "'");
    node.on_message(ctx, Input{port, message});
    ctx.reply_all();
  }
  ctx.begin_stop();
  ctx.cancel_held();
  node.stop(ctx);
  return PortMessages(ctx.published.begin() + static_cast<std::ptrdiff_t>(first), ctx.published.end());
}

PortMessages run_node(Node& node, const Params& params, const PortMessages& inputs) {
  RecordingContext ctx;
  return run_node(node, params, inputs, ctx);
}

}  // namespace vita::testing
