#include "../tree_node.hpp"

#include <algorithm>
#include <array>

namespace vita::core::bt {
namespace {

enum class Op { eq, ne, lt, le, gt, ge, exists, missing, truthy };

constexpr std::array<std::pair<std::string_view, Op>, 9> kOps{{
    {"==", Op::eq},
    {"!=", Op::ne},
    {"<", Op::lt},
    {"<=", Op::le},
    {">", Op::gt},
    {">=", Op::ge},
    {"exists", Op::exists},
    {"missing", Op::missing},
    {"truthy", Op::truthy},
}};

Op parse_op(const std::string& s) {
  for (const auto& [name, op] : kOps)
    if (name == s) return op;
  return Op::eq;  // unreachable after check_tree
}

bool needs_value(Op op) { return op != Op::exists && op != Op::missing && op != Op::truthy; }

bool truthy(const nlohmann::json& v) {
  if (v.is_null()) return false;
  if (v.is_boolean()) return v.get<bool>();
  if (v.is_number()) return v.get<double>() != 0.0;
  if (v.is_string()) return !v.get_ref<const std::string&>().empty();
  if (v.is_array() || v.is_object()) return !v.empty();
  return true;
}

// Ordering is defined for two numbers (whatever their integer/float kind) and two strings;
// anything else only compares equal or unequal.
bool compare(const nlohmann::json& a, Op op, const nlohmann::json& b) {
  if (a.is_number() && b.is_number()) {
    const double x = a.get<double>();
    const double y = b.get<double>();
    switch (op) {
      case Op::eq: return x == y;
      case Op::ne: return x != y;
      case Op::lt: return x < y;
      case Op::le: return x <= y;
      case Op::gt: return x > y;
      case Op::ge: return x >= y;
      default: return false;
    }
  }
  if (op == Op::eq) return a == b;
  if (op == Op::ne) return a != b;
  if (a.is_string() && b.is_string()) {
    const auto& x = a.get_ref<const std::string&>();
    const auto& y = b.get_ref<const std::string&>();
    switch (op) {
      case Op::lt: return x < y;
      case Op::le: return x <= y;
      case Op::gt: return x > y;
      case Op::ge: return x >= y;
      default: return false;
    }
  }
  return false;
}

class Condition final : public TreeNode {
 public:
  explicit Condition(NodeInit& in)
      : TreeNode(in.spec, in.ctx),
        key_(in.args["key"].get<std::string>()),
        op_(parse_op(in.args["op"].get<std::string>())),
        value_(in.args.value("value", nlohmann::json())) {}

 protected:
  Status on_tick() override {
    const Blackboard& bb = ctx().blackboard;
    const nlohmann::json* v = resolve(bb, key_);
    bool result = false;
    switch (op_) {
      case Op::exists: result = v != nullptr; break;
      case Op::missing: result = v == nullptr; break;
      case Op::truthy: result = v != nullptr && truthy(*v); break;
      default: result = v != nullptr && compare(*v, op_, substitute(value_, bb)); break;
    }
    return result ? Status::success : Status::failure;
  }

 private:
  std::string key_;
  Op op_;
  nlohmann::json value_;
};

std::unique_ptr<TreeNode> create(NodeInit& in) { return std::make_unique<Condition>(in); }

void check(const KindCheck& c) {
  const std::string op = c.args["op"].get<std::string>();
  if (needs_value(parse_op(op)) && !c.args.contains("value"))
    c.error("value", "op '" + op + "' compares with `value`, which is missing");
}

std::vector<std::string> op_names() {
  std::vector<std::string> out;
  for (const auto& [name, op] : kOps) out.emplace_back(name);
  return out;
}

}  // namespace

const NodeKind& condition_kind() {
  static const NodeKind k{"Condition",
                          Category::condition,
                          "succeeds when the blackboard value at `key` passes `op` against `value`",
                          {
                              arg("key", ParamType::string, "blackboard key"),
                              [] {
                                ArgSpec a = arg("op", ParamType::string, "comparison");
                                a.spec.one_of(op_names());
                                return a;
                              }(),
                              any_arg("value", true, "what to compare with ({key} allowed)"),
                          },
                          &create,
                          &check};
  return k;
}

}  // namespace vita::core::bt
