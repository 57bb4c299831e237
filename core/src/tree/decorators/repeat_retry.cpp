#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

// Repeat and Retry run their child again while it returns `Again` (SUCCESS for Repeat,
// FAILURE for Retry), `count` times in all; any other result ends them with that result.
// One child completion per tick: after each run the child is reset and the decorator reports
// RUNNING, so a long count never spins inside a single tick.
template <Status Again>
class RunAgain final : public CompositeNode {
 public:
  RunAgain(NodeInit& in, long long count) : CompositeNode(in.spec, in.ctx, std::move(in.children)), count_(count) {}

 protected:
  Status on_tick() override {
    const Status s = child().tick();
    if (s != Again) return s;
    if (++runs_ >= count_) return Again;
    child().halt();
    return Status::running;
  }
  void reset_state() override { runs_ = 0; }

 private:
  long long count_;
  long long runs_ = 0;
};

template <Status Again>
std::unique_ptr<TreeNode> create(NodeInit& in) {
  return std::make_unique<RunAgain<Again>>(in, in.args["count"].get<long long>());
}

ArgSpec count_arg(const char* doc) {
  ArgSpec a = arg("count", ParamType::integer, doc);
  a.spec.at_least(1);
  return a;
}

}  // namespace

const NodeKind& repeat_kind() {
  static const NodeKind k{"Repeat",
                          Category::decorator,
                          "runs its child to success `count` times; a child failure fails it",
                          {count_arg("how many successful runs")},
                          &create<Status::success>};
  return k;
}

const NodeKind& retry_kind() {
  static const NodeKind k{"Retry",
                          Category::decorator,
                          "runs its child again after a failure, up to `count` attempts in all",
                          {count_arg("attempts in all")},
                          &create<Status::failure>};
  return k;
}

}  // namespace vita::core::bt
