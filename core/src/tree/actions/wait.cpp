#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

// Never sleeps: it reports RUNNING on each tick until enough time has passed.
class Wait final : public TreeNode {
 public:
  explicit Wait(NodeInit& in) : TreeNode(in.spec, in.ctx), duration_(in.args["ms"].get<long long>()) {}

 protected:
  Status on_tick() override {
    if (starting()) started_ = now();
    return now() - started_ >= duration_ ? Status::success : Status::running;
  }

 private:
  std::chrono::milliseconds duration_;
  SteadyTime started_{};
};

std::unique_ptr<TreeNode> create(NodeInit& in) { return std::make_unique<Wait>(in); }

}  // namespace

const NodeKind& wait_kind() {
  static const NodeKind k{"Wait",
                          Category::action,
                          "runs for `ms` milliseconds, then succeeds",
                          {[] {
                            ArgSpec a = arg("ms", ParamType::integer, "duration in milliseconds");
                            a.spec.range(0, kMaxDurationMs);
                            return a;
                          }()},
                          &create};
  return k;
}

}  // namespace vita::core::bt
