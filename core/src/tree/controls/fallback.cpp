#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

// The mirror of Sequence: tries children in order until one succeeds.
class Fallback final : public CompositeNode {
 public:
  using CompositeNode::CompositeNode;

 protected:
  Status on_tick() override {
    for (; current_ < child_count(); ++current_) {
      const Status s = child(current_).tick();
      if (s != Status::failure) return s;
    }
    return Status::failure;
  }
  void reset_state() override { current_ = 0; }

 private:
  std::size_t current_ = 0;
};

std::unique_ptr<TreeNode> create(NodeInit& in) {
  return std::make_unique<Fallback>(in.spec, in.ctx, std::move(in.children));
}

}  // namespace

const NodeKind& fallback_kind() {
  static const NodeKind k{"Fallback", Category::control,
                          "ticks its children in order until one succeeds", {}, &create};
  return k;
}

}  // namespace vita::core::bt
