#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

class WaitMessage final : public TreeNode {
 public:
  explicit WaitMessage(NodeInit& in)
      : TreeNode(in.spec, in.ctx),
        source_(in.args["topic"].get<std::string>()),
        timeout_(in.args["timeout_ms"].get<long long>()),
        store_(in.args.value("store", std::string())),
        match_(in.args.value("match", nlohmann::json::object())),
        since_start_(in.args["since"].get<std::string>() == "start") {}

  void collect_subscriptions(std::vector<std::string>& out) const override { out.push_back(source_); }

 protected:
  Status on_tick() override {
    if (starting()) {
      started_ = now();
      if (since_start_) ctx().io.discard(source_);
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
  std::chrono::milliseconds timeout_;
  std::string store_;
  nlohmann::json match_;
  bool since_start_;
  SteadyTime started_{};
};

std::unique_ptr<TreeNode> create(NodeInit& in) { return std::make_unique<WaitMessage>(in); }

void check(const KindCheck& c) {
  const std::string topic = c.args["topic"].get<std::string>();
  if (!is_endpoint(topic)) c.error("topic", "expected \"node_id/port\", got \"" + topic + "\"");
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
            ArgSpec a = arg("timeout_ms", ParamType::integer, 0, "fail after this long; 0 waits forever");
            a.spec.range(0, kMaxDurationMs);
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
