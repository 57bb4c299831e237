#include "tree_node.hpp"

#include <algorithm>
#include <map>
#include <set>

namespace vita::core::bt {
namespace {

std::string node_key(const std::string& id, const std::string& arg_name = {}) {
  return "tree.nodes." + id + (arg_name.empty() ? "" : "." + arg_name);
}

SourceLoc loc_of(const TreeNodeSpec& n, const std::string& arg_name) {
  auto it = n.arg_locs.find(arg_name);
  return it != n.arg_locs.end() ? it->second : n.loc;
}

SourceLoc children_loc(const TreeNodeSpec& n) {
  for (const char* k : {"children", "child"}) {
    auto it = n.arg_locs.find(k);
    if (it != n.arg_locs.end()) return it->second;
  }
  return n.loc;
}

std::string where(const SourceLoc& loc) {
  if (loc.file.empty()) return "line " + std::to_string(loc.line);
  return loc.file + (loc.line > 0 ? ":" + std::to_string(loc.line) : "");
}

std::string known_types_text(const LeafRegistry& leaves) {
  std::string out;
  for (const NodeKind* k : builtin_kinds()) out += (out.empty() ? "" : ", ") + k->name;
  if (!leaves.empty()) {
    out += "; plugin leaves: ";
    bool first = true;
    for (const auto& [name, leaf] : leaves) {
      if (!leaf.type) continue;
      out += (first ? "" : ", ") + name;
      first = false;
    }
  }
  return out;
}

class Checker {
 public:
  Checker(const TreeSpec& spec, const LeafRegistry& leaves, TreeRequirements* req, const nlohmann::json* blackboard)
      : spec_(spec), leaves_(leaves), req_(req), blackboard_(blackboard) {}

  Diagnostics run() {
    for (const auto& [id, node] : spec_.nodes) check_node(node);
    const bool acyclic = check_cycles();
    if (acyclic && spec_.nodes.count(spec_.root)) check_size();
    check_root();
    return std::move(out_);
  }

 private:
  void error(SourceLoc loc, std::string key, std::string message) {
    out_.push_back(Diagnostic{std::move(loc), std::move(key), std::move(message)});
  }

  void check_node(const TreeNodeSpec& n) {
    for (const auto& c : n.children)
      if (!spec_.nodes.count(c))
        error(children_loc(n), node_key(n.id, "children"), "child '" + c + "' is not defined in [tree.nodes]");

    const std::optional<NodeKind> kind = find_kind(n.type, leaves_);
    if (!kind) {
      error(loc_of(n, "type"), node_key(n.id, "type"),
            n.type.empty() ? "missing `type` (known: " + known_types_text(leaves_) + ")"
                           : "unknown node type '" + n.type + "' (known: " + known_types_text(leaves_) + ")");
      return;
    }
    kinds_.emplace(n.id, *kind);

    bool args_ok = true;
    if (n.args.is_object()) {
      for (auto it = n.args.begin(); it != n.args.end(); ++it) {
        const ArgSpec* a = kind->find_arg(it.key());
        if (!a) {
          std::string takes;
          for (const auto& d : kind->args) takes += (takes.empty() ? "" : ", ") + d.spec.name;
          error(loc_of(n, it.key()), node_key(n.id, it.key()),
                "unknown argument '" + it.key() + "' for " + kind->name +
                    (takes.empty() ? " (it takes none)" : " (it takes: " + takes + ")"));
          args_ok = false;
          continue;
        }
        if (a->any_type) continue;
        const std::string problem = check_param(a->spec, it.value());
        if (!problem.empty()) {
          error(loc_of(n, it.key()), node_key(n.id, it.key()), problem);
          args_ok = false;
        }
      }
    }
    for (const auto& a : kind->args) {
      if (!a.spec.required() || a.optional || n.args.contains(a.spec.name)) continue;
      error(n.loc, node_key(n.id, a.spec.name),
            "missing required argument '" + a.spec.name + "' (" + std::string(to_string(a.spec.type)) + ") of " +
                kind->name);
      args_ok = false;
    }

    const std::size_t count = n.children.size();
    switch (kind->category) {
      case Category::control:
        if (count == 0) error(n.loc, node_key(n.id, "children"), kind->name + " needs at least one child");
        break;
      case Category::decorator:
        if (count != 1)
          error(count ? children_loc(n) : n.loc, node_key(n.id, "children"),
                kind->name + " takes exactly one child, got " + std::to_string(count));
        break;
      case Category::condition:
      case Category::action:
        if (count != 0)
          error(children_loc(n), node_key(n.id, "children"),
                kind->name + " is a leaf and takes no children, got " + std::to_string(count));
        break;
    }

    if (args_ok && kind->check) {
      const nlohmann::json args = args_with_defaults(*kind, n);
      kind->check(KindCheck{n, args, count, out_, blackboard_});
    }
    if (args_ok) valid_.insert(n.id);
  }

  // The defined children of `id`, in order.
  std::vector<const std::string*> children_of(const std::string& id) const {
    std::vector<const std::string*> out;
    for (const auto& c : spec_.nodes.at(id).children)
      if (spec_.nodes.count(c)) out.push_back(&c);
    return out;
  }

  // Depth-first over child links; a child that is still on the stack closes a cycle. With an
  // explicit stack: a chain of named nodes is as long as the file makes it. True when there
  // is no cycle.
  bool check_cycles() {
    std::map<std::string, int> state;  // 0 unseen, 1 on the stack, 2 done
    struct Visit {
      const std::string* id;
      std::vector<const std::string*> children;
      std::size_t next = 0;
    };
    std::vector<Visit> stack;
    bool acyclic = true;
    auto enter = [&](const std::string& id) {
      state[id] = 1;
      stack.push_back(Visit{&id, children_of(id)});
    };
    auto visit = [&](const std::string& start) {
      enter(start);
      while (!stack.empty()) {
        Visit& top = stack.back();
        if (top.next == top.children.size()) {
          state[*top.id] = 2;
          stack.pop_back();
          continue;
        }
        const std::string& c = *top.children[top.next++];
        if (state[c] == 1) {
          std::string path;
          bool on = false;
          for (const auto& v : stack) {
            on = on || *v.id == c;
            if (on) path += *v.id + " -> ";
          }
          error(children_loc(spec_.nodes.at(*top.id)), node_key(*top.id, "children"), "cycle in the tree: " + path + c);
          acyclic = false;
        } else if (state[c] == 0) {
          enter(spec_.nodes.find(c)->first);
        }
      }
    };
    // From the root first, so a cycle reads in the order the tree is written.
    if (spec_.nodes.count(spec_.root)) visit(spec_.nodes.find(spec_.root)->first);
    for (const auto& [id, n] : spec_.nodes)
      if (state[id] == 0) visit(id);
    return acyclic;
  }

  // Levels and node count of the tree built from the root, where a node used twice is built
  // twice. Counted per node id, children before parents, so shared nodes cost nothing here.
  void check_size() {
    struct Size {
      std::size_t depth = 0;
      std::size_t nodes = 0;                 // saturates just above the limit
      const std::string* deepest = nullptr;  // the child on a deepest path
    };
    std::map<std::string, Size> sizes;
    std::vector<std::pair<const std::string*, bool>> work{{&spec_.nodes.find(spec_.root)->first, false}};
    while (!work.empty()) {
      auto [id, children_done] = work.back();
      work.pop_back();
      if (sizes.count(*id)) continue;
      const auto children = children_of(*id);
      if (!children_done) {
        work.emplace_back(id, true);
        for (const std::string* c : children)
          if (!sizes.count(*c)) work.emplace_back(c, false);
        continue;
      }
      Size s{1, 1, nullptr};
      for (const std::string* c : children) {
        const Size& cs = sizes.at(*c);
        if (cs.depth + 1 > s.depth) {
          s.depth = cs.depth + 1;
          s.deepest = c;
        }
        s.nodes = std::min(s.nodes + cs.nodes, kMaxTreeNodes + 1);
      }
      sizes[*id] = s;
    }
    const Size& root = sizes.at(spec_.root);
    if (root.depth > kMaxTreeDepth) {
      // Named at the first node past the limit on a deepest path from the root.
      const std::string* at = &spec_.nodes.find(spec_.root)->first;
      std::string path = *at;
      for (std::size_t level = 1; level <= kMaxTreeDepth; ++level) {
        at = sizes.at(*at).deepest;
        if (level < 4) path += " -> " + *at;
      }
      error(spec_.nodes.at(*at).loc, node_key(*at),
            "the tree is more than " + std::to_string(kMaxTreeDepth) + " levels deep here (" + path + " -> ... -> " +
                *at + ", level " + std::to_string(kMaxTreeDepth + 1) + " of " + std::to_string(root.depth) +
                "); a behaviour tree may be at most " + std::to_string(kMaxTreeDepth) + " levels deep");
    }
    if (root.nodes > kMaxTreeNodes)
      error(spec_.loc, "tree.root",
            "the tree built from root '" + spec_.root + "' would have more than " + std::to_string(kMaxTreeNodes) +
                " nodes (a named node is built once for every parent that lists it, at every level); "
                "share less, or split the tree");
  }

  void check_root() {
    if (spec_.root.empty()) {
      error(spec_.loc, "tree.root", "the tree has no `root` (name one of [tree.nodes])");
      return;
    }
    if (!spec_.nodes.count(spec_.root)) {
      error(spec_.loc, "tree.root", "root '" + spec_.root + "' is not defined in [tree.nodes]");
      return;
    }
    // Requirements come only from what gets built: the nodes reachable from the root, in
    // the order they are written (a conflict is reported at the later use).
    std::set<std::string> seen;
    std::vector<const std::string*> work{&spec_.root};  // pre-order, children in order
    while (!work.empty()) {
      const std::string& id = *work.back();
      work.pop_back();
      if (!seen.insert(id).second) continue;
      const TreeNodeSpec& n = spec_.nodes.at(id);
      require(n);
      for (auto it = n.children.rbegin(); it != n.children.rend(); ++it)
        if (spec_.nodes.count(*it)) work.push_back(&*it);
    }
  }

  void require(const TreeNodeSpec& n) {
    if (!valid_.count(n.id)) return;
    const NodeKind& kind = kinds_.at(n.id);
    if (kind.leaf) return;
    const nlohmann::json args = args_with_defaults(kind, n);
    if (kind.name == "Publish") {
      const std::string topic = args["topic"].get<std::string>();
      const std::string type = args["message"].get<std::string>();
      auto [it, fresh] = outputs_.emplace(topic, std::make_pair(type, loc_of(n, "topic")));
      if (!fresh && it->second.first != type) {
        error(loc_of(n, "message"), node_key(n.id, "message"),
              "tree output '" + topic + "' is published as '" + type + "' here and as '" + it->second.first + "' at " +
                  where(it->second.second));
        return;
      }
      if (req_ && fresh) {
        req_->outputs[topic] = type;
        req_->output_locs[topic] = loc_of(n, "topic");
      }
    } else if (kind.name == "WaitMessage") {
      if (req_) req_->subscriptions.emplace(args["topic"].get<std::string>(), loc_of(n, "topic"));
    } else if (kind.name == "SetBlackboard") {
      if (req_)
        req_->writes.push_back({n.id, args["key"].get<std::string>(), args["op"].get<std::string>(),
                                args.value("value", nlohmann::json()), loc_of(n, "value")});
    } else if (kind.name == "CallService") {
      if (!req_) return;
      req_->calls.push_back({n.id, args["service"].get<std::string>(), args["body"], args.value("store", std::string()),
                             loc_of(n, "service")});
      TreeRequirements::ServiceUse use{args["service"].get<std::string>(), args["message"].get<std::string>(),
                                       loc_of(n, "service")};
      const bool known = std::any_of(req_->services.begin(), req_->services.end(), [&](const auto& u) {
        return u.service == use.service && u.request_type == use.request_type;
      });
      if (!known) req_->services.push_back(std::move(use));
    }
  }

  const TreeSpec& spec_;
  const LeafRegistry& leaves_;
  TreeRequirements* req_;
  const nlohmann::json* blackboard_;
  Diagnostics out_;
  std::map<std::string, NodeKind> kinds_;
  std::set<std::string> valid_;
  std::map<std::string, std::pair<std::string, SourceLoc>> outputs_;
};

}  // namespace

Diagnostics check_tree(const TreeSpec& spec, const LeafRegistry& leaves, TreeRequirements* requirements,
                       const nlohmann::json* initial_blackboard) {
  // A pipeline without [tree] is valid; it just has nothing to tick.
  if (!spec.present && spec.root.empty() && spec.nodes.empty()) return {};
  return Checker(spec, leaves, requirements, initial_blackboard).run();
}

}  // namespace vita::core::bt
