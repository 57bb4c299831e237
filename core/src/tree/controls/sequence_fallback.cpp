#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

// Sequence and Fallback are one control that goes on while its children return `Continue`
// (SUCCESS for a Sequence, FAILURE for a Fallback) and otherwise returns what the child did.
// It remembers the running child, so a RUNNING child resumes there instead of re-running the
// children already passed in this run.
template <Status Continue>
class OrderedControl final : public CompositeNode {
 public:
  using CompositeNode::CompositeNode;

 protected:
  Status on_tick() override {
    for (; current_ < child_count(); ++current_) {
      const Status s = child(current_).tick();
      if (s != Continue) return s;
    }
    return Continue;
  }
  void reset_state() override { current_ = 0; }

 private:
  std::size_t current_ = 0;
};

template <Status Continue>
std::unique_ptr<TreeNode> create(NodeInit& in) {
  return std::make_unique<OrderedControl<Continue>>(in.spec, in.ctx, std::move(in.children));
}

}  // namespace

const NodeKind& sequence_kind() {
  static const NodeKind k{"Sequence",
                          Category::control,
                          "ticks its children in order; fails at the first that fails",
                          {},
                          &create<Status::success>};
  return k;
}

const NodeKind& fallback_kind() {
  static const NodeKind k{
      "Fallback", Category::control, "ticks its children in order until one succeeds", {}, &create<Status::failure>};
  return k;
}

}  // namespace vita::core::bt
