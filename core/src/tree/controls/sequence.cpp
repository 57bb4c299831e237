#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

// Remembers the running child so that a RUNNING child resumes there instead of re-running
// the children that already succeeded in this run.
class Sequence final : public CompositeNode {
 public:
  using CompositeNode::CompositeNode;

 protected:
  Status on_tick() override {
    for (; current_ < child_count(); ++current_) {
      const Status s = child(current_).tick();
      if (s != Status::success) return s;
    }
    return Status::success;
  }
  void reset_state() override { current_ = 0; }

 private:
  std::size_t current_ = 0;
};

std::unique_ptr<TreeNode> create(NodeInit& in) {
  return std::make_unique<Sequence>(in.spec, in.ctx, std::move(in.children));
}

}  // namespace

const NodeKind& sequence_kind() {
  static const NodeKind k{"Sequence", Category::control,
                          "ticks its children in order; fails at the first that fails", {}, &create};
  return k;
}

}  // namespace vita::core::bt
