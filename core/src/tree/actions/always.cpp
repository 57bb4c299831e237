#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

class Always final : public TreeNode {
 public:
  Always(NodeInit& in, Status result) : TreeNode(in.spec, in.ctx), result_(result) {}

 protected:
  Status on_tick() override { return result_; }

 private:
  Status result_;
};

std::unique_ptr<TreeNode> create_success(NodeInit& in) { return std::make_unique<Always>(in, Status::success); }
std::unique_ptr<TreeNode> create_failure(NodeInit& in) { return std::make_unique<Always>(in, Status::failure); }

}  // namespace

const NodeKind& always_success_kind() {
  static const NodeKind k{"AlwaysSuccess", Category::action, "succeeds", {}, &create_success};
  return k;
}

const NodeKind& always_failure_kind() {
  static const NodeKind k{"AlwaysFailure", Category::action, "fails", {}, &create_failure};
  return k;
}

}  // namespace vita::core::bt
