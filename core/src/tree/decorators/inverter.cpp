#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

class Inverter final : public CompositeNode {
 public:
  using CompositeNode::CompositeNode;

 protected:
  Status on_tick() override {
    switch (child().tick()) {
      case Status::success: return Status::failure;
      case Status::failure: return Status::success;
      default: return Status::running;
    }
  }
};

std::unique_ptr<TreeNode> create(NodeInit& in) {
  return std::make_unique<Inverter>(in.spec, in.ctx, std::move(in.children));
}

}  // namespace

const NodeKind& inverter_kind() {
  static const NodeKind k{"Inverter", Category::decorator, "swaps its child's success and failure", {}, &create};
  return k;
}

}  // namespace vita::core::bt
