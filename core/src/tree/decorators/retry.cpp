#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

class Retry final : public CompositeNode {
 public:
  Retry(NodeInit& in, long long attempts)
      : CompositeNode(in.spec, in.ctx, std::move(in.children)), attempts_(attempts) {}

 protected:
  Status on_tick() override {
    const Status s = child().tick();
    if (s != Status::failure) return s;
    if (++failed_ >= attempts_) return Status::failure;
    child().halt();  // the next attempt starts next tick
    return Status::running;
  }
  void reset_state() override { failed_ = 0; }

 private:
  long long attempts_;
  long long failed_ = 0;
};

std::unique_ptr<TreeNode> create(NodeInit& in) {
  return std::make_unique<Retry>(in, in.args["count"].get<long long>());
}

}  // namespace

const NodeKind& retry_kind() {
  static const NodeKind k{"Retry",
                          Category::decorator,
                          "runs its child again after a failure, up to `count` attempts in all",
                          {[] {
                            ArgSpec a = arg("count", ParamType::integer, "attempts in all");
                            a.spec.at_least(1);
                            return a;
                          }()},
                          &create};
  return k;
}

}  // namespace vita::core::bt
