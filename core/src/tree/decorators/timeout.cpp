#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

class Timeout final : public CompositeNode {
 public:
  Timeout(NodeInit& in, std::chrono::milliseconds limit)
      : CompositeNode(in.spec, in.ctx, std::move(in.children)), limit_(limit) {}

 protected:
  Status on_tick() override {
    if (starting()) started_ = now();
    // A child that already ran out of time is not given another tick.
    if (child().status() == Status::running && expired()) return give_up();
    const Status s = child().tick();
    if (s == Status::running && expired()) return give_up();
    return s;
  }

 private:
  bool expired() const { return now() - started_ >= limit_; }
  Status give_up() {
    child().halt();
    return Status::failure;
  }

  std::chrono::milliseconds limit_;
  SteadyTime started_{};
};

std::unique_ptr<TreeNode> create(NodeInit& in) {
  return std::make_unique<Timeout>(in, std::chrono::milliseconds(in.args["ms"].get<long long>()));
}

}  // namespace

const NodeKind& timeout_kind() {
  static const NodeKind k{"Timeout",
                          Category::decorator,
                          "fails and halts its child when it is still running after `ms`",
                          {[] {
                            ArgSpec a = arg("ms", ParamType::integer, "time limit in milliseconds");
                            a.spec.range(0, kMaxDurationMs);
                            return a;
                          }()},
                          &create};
  return k;
}

}  // namespace vita::core::bt
