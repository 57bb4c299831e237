#include "tree_node.hpp"

#include <stdexcept>

namespace vita::core::bt {
namespace {

class Context final : public LeafContext {
 public:
  explicit Context(TreeContext& tree) : tree_(tree) {}
  Blackboard& blackboard() override { return tree_.blackboard; }
  spdlog::logger& log() override { return tree_.log; }
  std::chrono::steady_clock::time_point now() const override { return tree_.now(); }

 private:
  TreeContext& tree_;
};

// Hands tick/halt to a plugin's TreeLeaf; exceptions it throws fail the node (TreeNode::tick).
class PluginLeaf final : public TreeNode {
 public:
  PluginLeaf(NodeInit& in, std::unique_ptr<TreeLeaf> leaf)
      : TreeNode(in.spec, in.ctx), leaf_(std::move(leaf)), context_(in.ctx) {}

 protected:
  Status on_tick() override { return leaf_->tick(context_); }
  void on_halt() override { leaf_->halt(context_); }

 private:
  std::unique_ptr<TreeLeaf> leaf_;
  Context context_;
};

}  // namespace

std::unique_ptr<TreeNode> make_plugin_leaf(NodeInit& init, const LeafType& type,
                                           const std::filesystem::path& data_dir) {
  if (!type.create) throw std::runtime_error("leaf type '" + type.name + "' has no create function");
  std::unique_ptr<TreeLeaf> leaf = type.create(Params(init.args, data_dir));
  if (!leaf) throw std::runtime_error("leaf type '" + type.name + "' created no leaf for '" + init.spec.id + "'");
  return std::make_unique<PluginLeaf>(init, std::move(leaf));
}

}  // namespace vita::core::bt
