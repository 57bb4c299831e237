#include "tree_node.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <set>

namespace vita::core::bt {

struct Tree::Impl {
  Impl(TreeIO& io, std::shared_ptr<spdlog::logger> logger, nlohmann::json initial)
      : blackboard(std::move(initial)),
        log(std::move(logger)),
        ctx{io, blackboard, *log, clock_for_new_tree(), 0, {}} {}

  MapBlackboard blackboard;
  std::shared_ptr<spdlog::logger> log;
  TreeContext ctx;
  std::unique_ptr<TreeNode> root;
  std::vector<std::string> subscriptions;
};

namespace {

// check_tree has accepted the spec, so every lookup below succeeds. A named node used
// under several parents gets one instance per use: sharing one would mix their states.
std::unique_ptr<TreeNode> build_node(const TreeSpec& spec, const std::string& id, const LeafRegistry& leaves,
                                     TreeContext& ctx) {
  const TreeNodeSpec& n = spec.nodes.at(id);
  const std::optional<NodeKind> kind = find_kind(n.type, leaves);
  std::vector<std::unique_ptr<TreeNode>> children;
  for (const auto& c : n.children) children.push_back(build_node(spec, c, leaves, ctx));
  NodeInit init{n, args_with_defaults(*kind, n), std::move(children), ctx};
  if (kind->leaf) return make_plugin_leaf(init, *kind->leaf, kind->leaf_data_dir);
  return kind->create(init);
}

}  // namespace

Tree::Tree(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Tree::~Tree() = default;

std::unique_ptr<Tree> Tree::build(const TreeSpec& spec, const LeafRegistry& leaves, TreeIO& io,
                                  std::shared_ptr<spdlog::logger> log, nlohmann::json initial_blackboard) {
  if (!spec.present && spec.root.empty() && spec.nodes.empty()) throw Error("the pipeline has no [tree] to build");
  const Diagnostics problems = check_tree(spec, leaves, nullptr, &initial_blackboard);
  if (!problems.empty()) {
    std::string text = "invalid behaviour tree:";
    for (const auto& d : problems) text += "\n  " + d.str();
    throw Error(text);
  }
  if (!log) log = std::make_shared<spdlog::logger>("tree");  // no sinks: discards
  auto impl = std::make_unique<Impl>(io, std::move(log), std::move(initial_blackboard));
  try {
    impl->root = build_node(spec, spec.root, leaves, impl->ctx);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    throw Error("building the behaviour tree failed: " + std::string(e.what()));
  }
  impl->root->collect_subscriptions(impl->subscriptions);
  std::sort(impl->subscriptions.begin(), impl->subscriptions.end());
  impl->subscriptions.erase(std::unique(impl->subscriptions.begin(), impl->subscriptions.end()),
                            impl->subscriptions.end());
  return std::unique_ptr<Tree>(new Tree(std::move(impl)));
}

Status Tree::tick() {
  ++impl_->ctx.tick;
  return impl_->root->tick();
}

void Tree::halt() { impl_->root->halt(); }

Status Tree::status() const { return impl_->root->status(); }

std::uint64_t Tree::ticks() const { return impl_->ctx.tick; }

Blackboard& Tree::blackboard() { return impl_->blackboard; }

const Blackboard& Tree::blackboard() const { return impl_->blackboard; }

nlohmann::json Tree::blackboard_values() const { return impl_->blackboard.values(); }

void Tree::on_status_change(std::function<void(const StatusChange&)> callback) {
  impl_->ctx.on_change = std::move(callback);
}

std::vector<std::string> Tree::subscriptions() const { return impl_->subscriptions; }

}  // namespace vita::core::bt
