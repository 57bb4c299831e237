#include "../tree_node.hpp"

#include <spdlog/spdlog.h>

namespace vita::core::bt {
namespace {

class Log final : public TreeNode {
 public:
  explicit Log(NodeInit& in)
      : TreeNode(in.spec, in.ctx),
        text_(in.args["text"].get<std::string>()),
        level_(spdlog::level::from_str(in.args["level"].get<std::string>())) {}

 protected:
  Status on_tick() override {
    ctx().log.log(level_, "{}", substitute_text(text_, ctx().blackboard));
    return Status::success;
  }

 private:
  std::string text_;
  spdlog::level::level_enum level_;
};

std::unique_ptr<TreeNode> create(NodeInit& in) { return std::make_unique<Log>(in); }

}  // namespace

const NodeKind& log_kind() {
  static const NodeKind k{"Log",
                          Category::action,
                          "writes a line to the tree's log",
                          {
                              arg("text", ParamType::string, "the line ({key} allowed)"),
                              [] {
                                ArgSpec a =
                                    arg("level", ParamType::string, "info", "trace | debug | info | warn | error");
                                a.spec.one_of({"trace", "debug", "info", "warn", "error"});
                                return a;
                              }(),
                          },
                          &create};
  return k;
}

}  // namespace vita::core::bt
