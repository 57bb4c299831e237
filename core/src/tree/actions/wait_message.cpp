#include "../tree_node.hpp"

#include <spdlog/spdlog.h>

namespace vita::core::bt {
namespace {

bool valid_timeout(const nlohmann::json& t) {
  return t.is_number_integer() && t.get<long long>() >= 0 && static_cast<double>(t.get<long long>()) <= kMaxDurationMs;
}

// A "{key}" timeout whose blackboard value is no duration: when the tree is checked (the
// blackboard it starts from) and when the wait starts (a value set later).
std::string timeout_problem(const std::string& node_id, const nlohmann::json& arg, const nlohmann::json& value) {
  return "tree node '" + node_id + "': timeout_ms " + arg.dump() + " is " + value.dump() +
         " on the blackboard, expected milliseconds in [0, " + std::to_string(static_cast<long long>(kMaxDurationMs)) +
         "]";
}

class WaitMessage final : public TreeNode {
 public:
  explicit WaitMessage(NodeInit& in)
      : TreeNode(in.spec, in.ctx),
        source_(in.args["topic"].get<std::string>()),
        timeout_arg_(in.args["timeout_ms"]),
        store_(in.args.value("store", std::string())),
        match_(in.args.value("match", nlohmann::json::object())),
        since_start_(in.args["since"].get<std::string>() == "start") {}

  void collect_subscriptions(std::vector<std::string>& out) const override { out.push_back(source_); }

 protected:
  Status on_tick() override {
    if (starting()) {
      started_ = now();
      if (since_start_) ctx().io.discard(source_);
      // A "{key}" timeout is read when the wait starts, so a pipeline's blackboard (or --set
      // blackboard.KEY) sets it.
      const nlohmann::json t = substitute(timeout_arg_, ctx().blackboard);
      if (!valid_timeout(t)) {
        ctx().log.error("{}", timeout_problem(id(), timeout_arg_, t));
        return Status::failure;
      }
      timeout_ = std::chrono::milliseconds(t.get<long long>());
    }
    // Match values are resolved once per tick so "{key}" follows the blackboard.
    const nlohmann::json match = substitute(match_, ctx().blackboard);
    while (auto m = ctx().io.take(source_)) {
      if (!matches(*m, match)) continue;
      if (!store_.empty())
        ctx().blackboard.set(
            store_, {{"type", m->type}, {"body", m->body}, {"seq", m->header.seq}, {"source", m->header.source}});
      return Status::success;
    }
    if (timeout_.count() > 0 && now() - started_ >= timeout_) return Status::failure;
    return Status::running;
  }

 private:
  static bool matches(const Message& m, const nlohmann::json& match) {
    const nlohmann::json& body = m.body.json();
    for (auto it = match.begin(); it != match.end(); ++it) {
      auto v = body.find(it.key());
      if (v == body.end() || *v != it.value()) return false;
    }
    return true;
  }

  std::string source_;
  nlohmann::json timeout_arg_;  // milliseconds, or a "{key}" naming them
  std::chrono::milliseconds timeout_{0};
  std::string store_;
  nlohmann::json match_;
  bool since_start_;
  SteadyTime started_{};
};

std::unique_ptr<TreeNode> create(NodeInit& in) { return std::make_unique<WaitMessage>(in); }

void check(const KindCheck& c) {
  const std::string topic = c.args["topic"].get<std::string>();
  if (!is_endpoint(topic)) c.error("topic", "expected \"node_id/port\", got \"" + topic + "\"");
  const nlohmann::json& t = c.args["timeout_ms"];
  if (t.is_string()) {
    const auto key = whole_reference(t.get<std::string>());
    if (!key) {
      c.error("timeout_ms", "expected milliseconds or \"{key}\" naming them on the blackboard, got " + t.dump());
      return;
    }
    // The value the blackboard starts with ([blackboard], --set blackboard.KEY), so that vita
    // validate and Tree::build refuse a mistyped one; a key set later is read at the wait.
    const nlohmann::json* value = c.blackboard ? walk(*c.blackboard, *key) : nullptr;
    if (value && !value->is_null() && !valid_timeout(*value))
      c.error("timeout_ms", timeout_problem(c.node.id, t, *value));
  } else if (!valid_timeout(t)) {
    c.error("timeout_ms", "expected an integer in [0, " + std::to_string(static_cast<long long>(kMaxDurationMs)) +
                              "] or \"{key}\", got " + t.dump());
  }
}

}  // namespace

const NodeKind& wait_message_kind() {
  static const NodeKind k{
      "WaitMessage",
      Category::action,
      "runs until a (matching) message arrives from `topic`",
      {
          arg("topic", ParamType::string, "\"node_id/port\" to read"),
          [] {
            ArgSpec a = arg("timeout_ms", ParamType::integer, 0,
                            "fail after this long; 0 waits forever; \"{key}\": the blackboard's value when the wait "
                            "starts");
            a.spec.range(0, kMaxDurationMs);
            a.any_type = true;  // an integer or "{key}": check() tells which
            return a;
          }(),
          optional_arg("store", ParamType::string, "blackboard key for {type, body, seq, source}"),
          optional_arg("match", ParamType::table, "body fields the message must have ({key} allowed)"),
          [] {
            ArgSpec a =
                arg("since", ParamType::string, "queued", "queued: take older unread messages too; start: only newer");
            a.spec.one_of({"queued", "start"});
            return a;
          }(),
      },
      &create,
      &check};
  return k;
}

}  // namespace vita::core::bt
