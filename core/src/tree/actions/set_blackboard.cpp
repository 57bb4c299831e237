#include "../tree_node.hpp"

#include <spdlog/spdlog.h>

namespace vita::core::bt {
namespace {

class SetBlackboard final : public TreeNode {
 public:
  explicit SetBlackboard(NodeInit& in)
      : TreeNode(in.spec, in.ctx),
        key_(in.args["key"].get<std::string>()),
        op_(in.args["op"].get<std::string>()),
        value_(in.args.value("value", nlohmann::json())) {}

 protected:
  Status on_tick() override {
    Blackboard& bb = ctx().blackboard;
    if (op_ == "erase") {
      bb.erase(key_);
      return Status::success;
    }
    nlohmann::json value = substitute(value_, bb);
    if (op_ == "set") {
      bb.set(key_, std::move(value));
      return Status::success;
    }
    const nlohmann::json* old = bb.find(key_);
    if (op_ == "add") {
      const nlohmann::json base = old ? *old : nlohmann::json(0);
      if (!base.is_number() || !value.is_number())
        return refuse("add needs numbers, have " + base.dump() + " and " + value.dump());
      // Integers stay integers so counters compare and print as written.
      if (base.is_number_integer() && value.is_number_integer())
        bb.set(key_, base.get<long long>() + value.get<long long>());
      else bb.set(key_, base.get<double>() + value.get<double>());
      return Status::success;
    }
    // append
    if (!old) {
      bb.set(key_, nlohmann::json::array({std::move(value)}));
    } else if (old->is_array()) {
      nlohmann::json list = *old;
      list.push_back(std::move(value));
      bb.set(key_, std::move(list));
    } else if (old->is_string() && value.is_string()) {
      bb.set(key_, old->get<std::string>() + value.get<std::string>());
    } else {
      return refuse("append needs a list (or two strings), have " + old->dump());
    }
    return Status::success;
  }

 private:
  Status refuse(const std::string& why) {
    ctx().log.warn("tree node '{}': SetBlackboard '{}': {}", id(), key_, why);
    return Status::failure;
  }

  std::string key_;
  std::string op_;
  nlohmann::json value_;
};

std::unique_ptr<TreeNode> create(NodeInit& in) { return std::make_unique<SetBlackboard>(in); }

void check(const KindCheck& c) {
  const std::string op = c.args["op"].get<std::string>();
  if (op != "erase" && !c.args.contains("value")) c.error("value", "op '" + op + "' needs a `value`");
  if (op == "add" && c.args.contains("value") && !c.args["value"].is_number() && !c.args["value"].is_string())
    c.error("value", "op 'add' needs a number (or a \"{key}\" holding one), got " + c.args["value"].dump());
}

}  // namespace

const NodeKind& set_blackboard_kind() {
  static const NodeKind k{"SetBlackboard",
                          Category::action,
                          "writes, adds to, appends to or erases a blackboard value",
                          {
                              arg("key", ParamType::string, "blackboard key"),
                              any_arg("value", true, "the value ({key} allowed); not used by erase"),
                              [] {
                                ArgSpec a = arg("op", ParamType::string, "set", "set | add | append | erase");
                                a.spec.one_of({"set", "add", "append", "erase"});
                                return a;
                              }(),
                          },
                          &create,
                          &check};
  return k;
}

}  // namespace vita::core::bt
