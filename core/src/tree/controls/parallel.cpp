#include "../tree_node.hpp"

namespace vita::core::bt {
namespace {

class Parallel final : public CompositeNode {
 public:
  Parallel(NodeInit& in, std::size_t success_threshold, std::size_t failure_threshold)
      : CompositeNode(in.spec, in.ctx, std::move(in.children)),
        success_threshold_(success_threshold),
        failure_threshold_(failure_threshold) {}

 protected:
  Status on_tick() override {
    const std::size_t n = child_count();
    std::size_t succeeded = 0;
    std::size_t failed = 0;
    for (std::size_t i = 0; i < n; ++i) {
      // Finished children keep their result until the Parallel itself finishes.
      Status s = child(i).status();
      if (!completed(s)) s = child(i).tick();
      if (s == Status::success) ++succeeded;
      if (s == Status::failure) ++failed;
    }
    // The rest (still RUNNING) are halted by on_finished() once the result is reported.
    if (succeeded >= success_threshold_) return Status::success;
    if (failed >= failure_threshold_ || n - failed < success_threshold_) return Status::failure;
    return Status::running;
  }

 private:
  std::size_t success_threshold_;
  std::size_t failure_threshold_;
};

std::unique_ptr<TreeNode> create(NodeInit& in) {
  const std::size_t n = in.children.size();
  const std::size_t st = in.args.contains("success_threshold") ? in.args["success_threshold"].get<std::size_t>() : n;
  const std::size_t ft = in.args["failure_threshold"].get<std::size_t>();
  return std::make_unique<Parallel>(in, st, ft);
}

void check(const KindCheck& c) {
  for (const char* name : {"success_threshold", "failure_threshold"}) {
    if (!c.args.contains(name)) continue;
    const auto v = c.args[name].get<long long>();
    if (v > static_cast<long long>(c.child_count))
      c.error(name, std::string(name) + " " + std::to_string(v) + " is larger than the number of children (" +
                        std::to_string(c.child_count) + ")");
  }
}

}  // namespace

const NodeKind& parallel_kind() {
  static const NodeKind k{
      "Parallel",
      Category::control,
      "ticks all children each tick; succeeds or fails when enough of them did",
      {
          [] {
            ArgSpec a =
                optional_arg("success_threshold", ParamType::integer, "children that must succeed (default: all)");
            a.spec.at_least(1);
            return a;
          }(),
          [] {
            ArgSpec a = arg("failure_threshold", ParamType::integer, 1, "children whose failure fails the Parallel");
            a.spec.at_least(1);
            return a;
          }(),
      },
      &create,
      &check};
  return k;
}

}  // namespace vita::core::bt
