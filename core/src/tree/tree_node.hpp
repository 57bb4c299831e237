// Internal building blocks of the behaviour tree: the node base classes, the table of node
// types (with the argument specs check_tree and the builder share) and blackboard helpers.
#pragma once

#include "clock.hpp"

#include <vita/contract.hpp>
#include <vita/core/diagnostics.hpp>
#include <vita/core/pipeline_spec.hpp>
#include <vita/core/tree/tree.hpp>
#include <vita/tree_leaf.hpp>

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace vita::core::bt {

// What every node of one tree shares. It lives in Tree::Impl and outlives the nodes.
struct TreeContext {
  TreeIO& io;
  Blackboard& blackboard;
  spdlog::logger& log;
  ClockFn now;
  std::uint64_t tick = 0;
  std::function<void(const StatusChange&)> on_change;
};

inline bool completed(Status s) { return s == Status::success || s == Status::failure; }

class TreeNode {
 public:
  TreeNode(const TreeNodeSpec& spec, TreeContext& ctx) : id_(spec.id), type_(spec.type), ctx_(ctx) {}
  virtual ~TreeNode() = default;
  TreeNode(const TreeNode&) = delete;
  TreeNode& operator=(const TreeNode&) = delete;

  // A node left SUCCESS/FAILURE by an earlier run starts over from IDLE.
  Status tick();
  // RUNNING: cancels its work (and its running children) first. Always ends IDLE.
  void halt();

  Status status() const { return status_; }
  const std::string& id() const { return id_; }
  const std::string& type() const { return type_; }

  // Sources of the WaitMessage leaves in this subtree.
  virtual void collect_subscriptions(std::vector<std::string>& out) const { (void)out; }

 protected:
  // status() still holds the previous status here, so IDLE means "starting".
  virtual Status on_tick() = 0;
  // Only called while RUNNING, before the node is reset to IDLE.
  virtual void on_halt() {}
  // After SUCCESS or FAILURE has been reported; composites reset their children here so
  // the next run starts clean.
  virtual void on_finished() {}

  bool starting() const { return status_ == Status::idle; }
  TreeContext& ctx() { return ctx_; }
  SteadyTime now() const { return ctx_.now(); }

 private:
  void set_status(Status to);

  std::string id_;
  std::string type_;
  TreeContext& ctx_;
  Status status_ = Status::idle;
};

// Controls and decorators.
class CompositeNode : public TreeNode {
 public:
  CompositeNode(const TreeNodeSpec& spec, TreeContext& ctx, std::vector<std::unique_ptr<TreeNode>> children)
      : TreeNode(spec, ctx), children_(std::move(children)) {}

  void collect_subscriptions(std::vector<std::string>& out) const override {
    for (const auto& c : children_) c->collect_subscriptions(out);
  }

 protected:
  void on_halt() override { reset(); }
  void on_finished() override { reset(); }
  // Per-run state (current child, counters) back to its initial value.
  virtual void reset_state() {}

  void halt_children() {
    for (auto& c : children_) c->halt();
  }
  TreeNode& child(std::size_t i = 0) { return *children_[i]; }
  std::size_t child_count() const { return children_.size(); }

 private:
  void reset() {
    halt_children();
    reset_state();
  }
  std::vector<std::unique_ptr<TreeNode>> children_;
};

// ---- node types -------------------------------------------------------------------------

enum class Category { control, decorator, condition, action };
std::string_view to_string(Category c);

struct ArgSpec {
  ParamSpec spec;
  bool any_type = false;  // any JSON value (Condition.value, SetBlackboard.value)
  bool optional = false;  // may be left out although it has no default
};

// Shorthands so the type tables read as declarations.
ArgSpec arg(std::string name, ParamType type, std::string doc);
ArgSpec arg(std::string name, ParamType type, nlohmann::json def, std::string doc);
ArgSpec optional_arg(std::string name, ParamType type, std::string doc);
ArgSpec any_arg(std::string name, bool optional, std::string doc);

// The longest time an argument in milliseconds may name: a day. A session lasts minutes; a
// longer value is a typo, and values near INT64_MAX overflow the clock when added to now.
constexpr double kMaxDurationMs = 24.0 * 60 * 60 * 1000;

struct NodeInit {
  const TreeNodeSpec& spec;
  nlohmann::json args;  // every declared argument that is set, defaults filled in
  std::vector<std::unique_ptr<TreeNode>> children;
  TreeContext& ctx;
};

// Rules of one type that a single ParamSpec cannot express (choices depending on another
// argument, formats, the child count). Only called once every argument has the right type.
struct KindCheck {
  const TreeNodeSpec& node;
  const nlohmann::json& args;  // defaults filled in
  std::size_t child_count;
  Diagnostics& out;
  const nlohmann::json* blackboard = nullptr;  // the blackboard the tree starts from, when known

  void error(const std::string& arg_name, const std::string& message) const;
};

struct NodeKind {
  std::string name;
  Category category = Category::action;
  std::string summary;
  std::vector<ArgSpec> args;
  std::unique_ptr<TreeNode> (*create)(NodeInit& init) = nullptr;
  void (*check)(const KindCheck& c) = nullptr;
  const LeafType* leaf = nullptr;       // plugin leaf types: built through this instead of create
  std::filesystem::path leaf_data_dir;  // its library's data folder (Params::data_dir())

  const ArgSpec* find_arg(std::string_view arg_name) const;
};

// Each built-in type's table, defined next to its implementation.
const NodeKind& sequence_kind();
const NodeKind& fallback_kind();
const NodeKind& parallel_kind();
const NodeKind& repeat_kind();
const NodeKind& retry_kind();
const NodeKind& timeout_kind();
const NodeKind& inverter_kind();
const NodeKind& force_success_kind();
const NodeKind& force_failure_kind();
const NodeKind& condition_kind();
const NodeKind& publish_kind();
const NodeKind& wait_message_kind();
const NodeKind& call_service_kind();
const NodeKind& set_blackboard_kind();
const NodeKind& wait_kind();
const NodeKind& log_kind();
const NodeKind& always_success_kind();
const NodeKind& always_failure_kind();

const std::vector<const NodeKind*>& builtin_kinds();
// A built-in type, else a plugin leaf type from `leaves`; nullopt when neither has it.
std::optional<NodeKind> find_kind(const std::string& type, const LeafRegistry& leaves);
// The declared arguments of `node` with defaults filled in (unknown ones left out).
nlohmann::json args_with_defaults(const NodeKind& kind, const TreeNodeSpec& node);

std::unique_ptr<TreeNode> make_plugin_leaf(NodeInit& init, const LeafType& type, const std::filesystem::path& data_dir);

// Shared argument checks for the kinds' check functions.
bool is_endpoint(const std::string& s);  // "node/name" with both parts non-empty
void check_message_type(const KindCheck& c, const std::string& arg_name);

// ---- blackboard -------------------------------------------------------------------------

class MapBlackboard : public Blackboard {
 public:
  explicit MapBlackboard(nlohmann::json initial);
  const nlohmann::json* find(std::string_view key) const override;
  void set(std::string_view key, nlohmann::json value) override;
  void erase(std::string_view key) override;
  const nlohmann::json& values() const { return values_; }

 private:
  nlohmann::json values_;
};

// The value at dotted `path` inside `value` ("body.text", "list.0" into arrays); `value`
// itself for "". Null when absent.
const nlohmann::json* walk(const nlohmann::json& value, std::string_view path);

// A blackboard value by key, where "answer.body.text" or "list.0" walks into objects and
// arrays of the value stored under the first part (a key that itself contains dots is found
// first as written). Null when absent.
const nlohmann::json* resolve(const Blackboard& bb, std::string_view key);

// "{key}" as a whole string becomes the value itself (keeping its JSON type); inside a
// longer string it is replaced by the value's text; "{{" and "}}" stand for braces. A
// missing key gives null (whole string) or "" (inside text). Tables and lists are walked.
nlohmann::json substitute(const nlohmann::json& value, const Blackboard& bb);
// The key of a string that is exactly one "{key}" reference, if it is one.
std::optional<std::string> whole_reference(const std::string& s);
std::string substitute_text(const std::string& text, const Blackboard& bb);
// The text a value stands for inside a string: strings as they are, others as JSON.
std::string value_text(const nlohmann::json& value);

}  // namespace vita::core::bt
