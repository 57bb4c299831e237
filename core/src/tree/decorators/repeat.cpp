#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

// One child completion per tick: after each success the child is reset and the Repeat
// reports RUNNING, so a long count never spins inside a single tick.
class Repeat final : public CompositeNode {
 public:
  Repeat(NodeInit& in, long long count)
      : CompositeNode(in.spec, in.ctx, std::move(in.children)), count_(count) {}

 protected:
  Status on_tick() override {
    const Status s = child().tick();
    if (s != Status::success) return s;
    if (++done_ >= count_) return Status::success;
    child().halt();
    return Status::running;
  }
  void reset_state() override { done_ = 0; }

 private:
  long long count_;
  long long done_ = 0;
};

std::unique_ptr<TreeNode> create(NodeInit& in) {
  return std::make_unique<Repeat>(in, in.args["count"].get<long long>());
}

}  // namespace

const NodeKind& repeat_kind() {
  static const NodeKind k{"Repeat",
                          Category::decorator,
                          "runs its child to success `count` times; a child failure fails it",
                          {[] {
                            ArgSpec a = arg("count", ParamType::integer, "how many successful runs");
                            a.spec.at_least(1);
                            return a;
                          }()},
                          &create};
  return k;
}

}  // namespace vita::core::bt
