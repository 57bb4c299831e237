#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

// ForceSuccess and ForceFailure: the child's result, once it has one, is replaced.
class Force final : public CompositeNode {
 public:
  Force(NodeInit& in, Status result) : CompositeNode(in.spec, in.ctx, std::move(in.children)), result_(result) {}

 protected:
  Status on_tick() override {
    const Status s = child().tick();
    return s == Status::running ? s : result_;
  }

 private:
  Status result_;
};

std::unique_ptr<TreeNode> create_success(NodeInit& in) { return std::make_unique<Force>(in, Status::success); }
std::unique_ptr<TreeNode> create_failure(NodeInit& in) { return std::make_unique<Force>(in, Status::failure); }

}  // namespace

const NodeKind& force_success_kind() {
  static const NodeKind k{
      "ForceSuccess", Category::decorator, "succeeds once its child finished, either way", {}, &create_success};
  return k;
}

const NodeKind& force_failure_kind() {
  static const NodeKind k{
      "ForceFailure", Category::decorator, "fails once its child finished, either way", {}, &create_failure};
  return k;
}

}  // namespace vita::core::bt
