#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

class Publish final : public TreeNode {
 public:
  explicit Publish(NodeInit& in)
      : TreeNode(in.spec, in.ctx),
        topic_(in.args["topic"].get<std::string>()),
        type_(in.args["message"].get<std::string>()),
        body_(in.args["body"]) {}

 protected:
  Status on_tick() override {
    Message m;
    m.type = type_;
    m.body = substitute(body_, ctx().blackboard);
    ctx().io.publish(topic_, std::move(m));
    return Status::success;
  }

 private:
  std::string topic_;
  std::string type_;
  nlohmann::json body_;
};

std::unique_ptr<TreeNode> create(NodeInit& in) { return std::make_unique<Publish>(in); }

void check(const KindCheck& c) {
  const std::string topic = c.args["topic"].get<std::string>();
  if (topic.empty() || topic.find('/') != std::string::npos)
    c.error("topic", "expected an output name without '/' (nodes read it as \"tree/<topic>\"), got \"" + topic + "\"");
  // The runtime publishes the status events on "tree/status"; sharing it would mix streams.
  if (topic == "status")
    c.error("topic", "\"status\" is reserved for the tree's status events (\"tree/status\"); choose another topic");
  check_message_type(c, "message");
}

}  // namespace

const NodeKind& publish_kind() {
  static const NodeKind k{"Publish",
                          Category::action,
                          "publishes a message on the tree output `topic`",
                          {
                              arg("topic", ParamType::string, "tree output name (wired as \"tree/<topic>\")"),
                              arg("message", ParamType::string, "record", "message type"),
                              arg("body", ParamType::table, nlohmann::json::object(), "message body ({key} allowed)"),
                          },
                          &create,
                          &check};
  return k;
}

}  // namespace vita::core::bt
