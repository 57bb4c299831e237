#include "../tree_node.hpp"

#include <spdlog/spdlog.h>

namespace vita::core::bt {
namespace {

class CallService final : public TreeNode {
 public:
  explicit CallService(NodeInit& in)
      : TreeNode(in.spec, in.ctx),
        service_(in.args["service"].get<std::string>()),
        type_(in.args["message"].get<std::string>()),
        body_(in.args["body"]),
        deadline_(in.args["deadline_ms"].get<long long>()),
        store_(in.args.value("store", std::string())) {}

 protected:
  Status on_tick() override {
    if (starting()) {
      Message request;
      request.type = type_;
      request.body = substitute(body_, ctx().blackboard);
      started_ = ctx().now();
      call_ = ctx().io.call(service_, std::move(request), deadline_);
    }
    // Checked in the starting tick too: an in-process service may already have answered.
    auto result = ctx().io.reply(*call_);
    if (!result) return Status::running;
    call_.reset();
    // How long the call took, for session records that report the latency of each stage.
    if (!store_.empty())
      ctx().blackboard.set(store_ + "_ms", std::chrono::duration<double, std::milli>(ctx().now() - started_).count());
    if (result->ok()) {
      if (!store_.empty()) {
        ctx().blackboard.set(store_, result->reply.body.json());
        ctx().blackboard.erase(store_ + "_error");
      }
      return Status::success;
    }
    std::string error = std::string(to_string(result->status));
    if (!result->error.empty()) error += ": " + result->error;
    if (!store_.empty()) ctx().blackboard.set(store_ + "_error", error);
    // Logged even when stored: a tree that fails for a call must say which call and why.
    ctx().log.warn("tree node '{}': call of '{}' failed: {}", id(), service_, error);
    return Status::failure;
  }

  void on_halt() override {
    if (call_) ctx().io.cancel(*call_);
    call_.reset();
  }

 private:
  std::string service_;
  std::string type_;
  nlohmann::json body_;
  std::chrono::milliseconds deadline_;
  std::string store_;
  std::optional<std::uint64_t> call_;
  std::chrono::steady_clock::time_point started_;
};

std::unique_ptr<TreeNode> create(NodeInit& in) { return std::make_unique<CallService>(in); }

void check(const KindCheck& c) {
  const std::string service = c.args["service"].get<std::string>();
  if (!is_endpoint(service)) c.error("service", "expected \"node_id/service\", got \"" + service + "\"");
  check_message_type(c, "message");
}

}  // namespace

const NodeKind& call_service_kind() {
  static const NodeKind k{
      "CallService",
      Category::action,
      "calls a node's service; succeeds with an ok reply",
      {
          arg("service", ParamType::string, "\"node_id/service\" to call"),
          arg("message", ParamType::string, "record", "request message type"),
          arg("body", ParamType::table, nlohmann::json::object(), "request body ({key} allowed)"),
          [] {
            ArgSpec a = arg("deadline_ms", ParamType::integer, 1000, "fail when no reply came in this long");
            a.spec.range(1, kMaxDurationMs);
            return a;
          }(),
          optional_arg("store", ParamType::string, "blackboard key for the reply body (errors: <store>_error)"),
      },
      &create,
      &check};
  return k;
}

}  // namespace vita::core::bt
