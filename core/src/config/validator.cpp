#include <vita/core/validator.hpp>

#include <vita/core/tree/tree.hpp>
#include <vita/messages.hpp>

#include "tree/tree_node.hpp"

#include <algorithm>
#include <optional>
#include <set>

namespace vita::core {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The topic every tree publishes its root status on, whether or not it has Publish nodes.
constexpr const char* kStatusTopic = "status";
constexpr const char* kStatusType = "record";

template <typename List>
std::string names_of(const List& list) {
  std::string out;
  for (const auto& e : list) out += (out.empty() ? "" : ", ") + e.name;
  return out.empty() ? "(none)" : out;
}

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& i : items) out += (out.empty() ? "" : ", ") + i;
  return out.empty() ? "(none)" : out;
}

std::string q(const std::string& s) { return "'" + s + "'"; }

std::string node_key(const std::string& id) { return "node[" + id + "]"; }

std::optional<std::pair<std::string, std::string>> split_ref(const std::string& s) {
  const auto slash = s.find('/');
  if (slash == std::string::npos || slash == 0 || slash + 1 == s.size()) return std::nullopt;
  return std::make_pair(s.substr(0, slash), s.substr(slash + 1));
}

// An empty path means "not set" (see check_param) and stays empty. A path whose first
// component is {records} or {models} lies under the pipeline's directory of that name;
// nothing else in braces is a placeholder, so a typo is an error instead of a directory
// named "{record}". Returns nullopt for such a typo.
std::optional<std::string> resolve_path(const std::string& value, const fs::path& base, const PipelineSpec& spec) {
  if (value.empty()) return value;
  if (value.front() == '{') {
    const std::string first = value.substr(0, value.find('/'));
    const fs::path* dir = first == "{records}" ? &spec.records_dir : first == "{models}" ? &spec.models_dir : nullptr;
    if (!dir) return std::nullopt;
    const std::string rest = value.substr(first.size());
    return (rest.empty() ? *dir : *dir / fs::path(rest).relative_path()).lexically_normal().string();
  }
  fs::path p(value);
  if (p.is_absolute() || base.empty()) return p.lexically_normal().string();
  return (base / p).lexically_normal().string();
}

std::string placeholder_error(const std::string& value) {
  return json(value).dump() +
         ": a path may start with {records} or {models}, the pipeline's directories "
         "([pipeline] records and models), and has no other placeholders";
}

class Validator {
 public:
  Validator(const PipelineSpec& spec, PluginRegistry& registry, ValidationResult& out)
      : spec_(spec), registry_(registry), out_(out) {}

  void run() {
    if (spec_.nodes.empty() && !spec_.tree.present) {
      // A run of it would start nothing and wait for a signal; most often an include that
      // should have brought the nodes and the tree was cut off or left out.
      std::string files;
      for (const auto& f : spec_.files) files += (files.empty() ? "" : ", ") + f.string();
      error(SourceLoc{spec_.file.string(), 0, 0}, "",
            "nothing to run: the pipeline has no [[node]] and no [tree] (files read: " +
                (files.empty() ? spec_.file.string() : files) + "); is an include missing or cut off?");
      return;
    }
    std::set<std::string> seen;
    for (const auto& n : spec_.nodes) {
      // The loader reports duplicates and keeps only the first; a spec built otherwise
      // gets the same treatment here without a second message.
      if (!seen.insert(n.id).second) continue;
      order_.push_back(&n);
      resolve_node(n);
    }
    for (const NodeSpec* n : order_) check_wiring(*n);
    check_tree();
  }

 private:
  void error(SourceLoc loc, std::string key, std::string message) {
    out_.errors.push_back(Diagnostic{std::move(loc), std::move(key), std::move(message)});
  }

  void resolve_node(const NodeSpec& n) {
    // An empty plugin name was reported by the loader.
    if (n.plugin.empty()) return;
    const SourceLoc at = n.plugin_loc.line > 0 ? n.plugin_loc : n.loc;
    if (registry_.locate(n.plugin).empty()) {
      std::string where;
      for (const auto& p : registry_.search_paths()) where += (where.empty() ? "" : ", ") + p.string();
      error(at, node_key(n.id) + ".plugin",
            "unknown plugin " + q(n.plugin) + "; available: " + join(registry_.available()) +
                " (searched: " + (where.empty() ? "no directories" : where) + ")");
      return;
    }
    std::shared_ptr<const PluginLibrary> lib;
    try {
      lib = registry_.load(n.plugin);
    } catch (const std::exception& e) {
      error(at, node_key(n.id) + ".plugin", e.what());
      return;
    }
    libraries_[n.id] = lib;

    const Contract& c = lib->contract();
    json given = json::object();
    for (const auto& [name, pv] : n.params) given[name] = pv.value;
    // Relative default paths are taken relative to the file declaring the node, as a value
    // written there would be; an empty path means "not set" and stays empty.
    const fs::path node_dir = n.loc.file.empty() ? fs::path() : fs::path(n.loc.file).parent_path();
    ResolvedParams resolved =
        resolve_params(c, given, [&](const ParamSpec& ps, const std::string& value, bool is_default) {
          const fs::path& base = is_default ? node_dir : n.params.at(ps.name).base_dir;
          if (auto path = resolve_path(value, base, spec_)) return *path;
          throw ConfigError(ps.name, (is_default ? "the default of plugin " + q(c.name) + ": " : std::string()) +
                                         placeholder_error(value));
        });
    for (auto& e : resolved.errors)
      error(e.given ? n.params.at(e.name).loc : n.loc, node_key(n.id) + ".params." + e.name, std::move(e.message));
    const bool params_ok = resolved.ok();
    json values = std::move(resolved.values);
    if (params_ok) out_.nodes[n.id] = ResolvedNode{&n, lib, Params(std::move(values), lib->data_dir())};
  }

  const Contract* contract_of(const std::string& id) const {
    auto it = libraries_.find(id);
    return it == libraries_.end() ? nullptr : &it->second->contract();
  }

  bool node_exists(const std::string& id) const {
    return std::any_of(order_.begin(), order_.end(), [&](const NodeSpec* n) { return n->id == id; });
  }

  std::string node_list() const {
    std::vector<std::string> ids;
    for (const NodeSpec* n : order_) ids.push_back(n->id);
    return join(ids);
  }

  void check_wiring(const NodeSpec& n) {
    const Contract* c = contract_of(n.id);
    if (!c) return;  // its plugin did not load; already reported
    std::set<std::string> wired;
    std::set<std::string> sources;  // "port<-node/port": each producer feeds a port once
    for (const auto& in : n.inputs) {
      const std::string key = node_key(n.id) + ".inputs." + in.port;
      wired.insert(in.port);
      if (!in.from_node.empty() && !sources.insert(in.port + "<-" + in.from_node + "/" + in.from_port).second) {
        error(in.loc, key, q(in.from_node + "/" + in.from_port) + " is wired to input " + q(in.port) + " twice");
        continue;
      }
      const PortSpec* port = c->find_input(in.port);
      if (in.from_node.empty()) {
        // The loader reported the wiring string; the port itself can still be wrong.
        if (!port)
          error(in.loc, key,
                "plugin " + q(c->name) + " has no input " + q(in.port) + "; inputs: " + names_of(c->inputs));
        continue;
      }
      if (!port) {
        error(in.loc, key, "plugin " + q(c->name) + " has no input " + q(in.port) + "; inputs: " + names_of(c->inputs));
        continue;
      }
      if (in.from_node == "tree") {
        tree_inputs_.push_back({&n, &in, port});
        continue;
      }
      if (!node_exists(in.from_node)) {
        error(in.loc, key,
              "unknown node " + q(in.from_node) + " in " + q(in.from_node + "/" + in.from_port) +
                  "; nodes: " + node_list() + " (or tree/<topic>)");
        continue;
      }
      const Contract* pc = contract_of(in.from_node);
      if (!pc) continue;
      const PortSpec* out = pc->find_output(in.from_port);
      if (!out) {
        error(in.loc, key,
              "node " + q(in.from_node) + " (" + pc->name + ") has no output " + q(in.from_port) +
                  "; outputs: " + names_of(pc->outputs));
        continue;
      }
      if (!msg::types_compatible(out->type, port->type))
        error(in.loc, key,
              "type mismatch: " + q(in.from_node + "/" + in.from_port) + " produces " + q(out->type) + " but input " +
                  q(in.port) + " of " + q(n.id) + " takes " + q(port->type));
    }
    for (const auto& p : c->inputs)
      if (p.required && !wired.count(p.name))
        error(n.loc, node_key(n.id) + ".inputs." + p.name,
              "required input " + q(p.name) + " (" + p.type + ") of plugin " + q(c->name) + " is not wired");

    std::set<std::string> called;
    for (const auto& call : n.calls) {
      const std::string key = node_key(n.id) + ".calls." + call.service;
      called.insert(call.service);
      const ServiceSpec* mine = c->find_call(call.service);
      if (!mine) {
        error(call.loc, key,
              "plugin " + q(c->name) + " calls no service " + q(call.service) + "; it calls: " + names_of(c->calls));
        continue;
      }
      if (call.to_node.empty()) continue;  // malformed, reported by the loader
      if (!node_exists(call.to_node)) {
        error(call.loc, key, "unknown node " + q(call.to_node) + "; nodes: " + node_list());
        continue;
      }
      const Contract* pc = contract_of(call.to_node);
      if (!pc) continue;
      const ServiceSpec* offer = pc->find_offer(call.to_service);
      if (!offer) {
        error(call.loc, key,
              "node " + q(call.to_node) + " (" + pc->name + ") offers no service " + q(call.to_service) +
                  "; it offers: " + names_of(pc->offers));
        continue;
      }
      const std::string target = q(call.to_node + "/" + call.to_service);
      if (!msg::types_compatible(mine->request_type, offer->request_type))
        error(call.loc, key,
              "request type mismatch: " + q(call.service) + " sends " + q(mine->request_type) + " but " + target +
                  " takes " + q(offer->request_type));
      if (!msg::types_compatible(offer->reply_type, mine->reply_type))
        error(call.loc, key,
              "reply type mismatch: " + target + " replies " + q(offer->reply_type) + " but " + q(call.service) +
                  " expects " + q(mine->reply_type));
    }
    for (const auto& s : c->calls)
      if (s.required && !called.count(s.name))
        error(n.loc, node_key(n.id) + ".calls." + s.name,
              "required call " + q(s.name) + " (" + s.request_type + " -> " + s.reply_type + ") of plugin " +
                  q(c->name) + " is not wired");
  }

  bt::LeafRegistry collect_leaves() {
    bt::LeafRegistry leaves;
    std::map<std::string, std::string> owner;  // leaf type -> plugin, for clash messages
    auto add = [&](const std::shared_ptr<const PluginLibrary>& library, const SourceLoc& loc, const std::string& key) {
      const PluginLibrary& lib = *library;
      // Leaf code lives in the library: the runtime must keep it loaded while the tree runs.
      if (!lib.leaf_types().empty()) out_.leaf_libraries.push_back(library);
      for (const LeafType* t : lib.leaf_types()) {
        auto [it, fresh] = leaves.emplace(t->name, bt::PluginLeafType(t, lib.data_dir()));
        if (fresh) {
          owner[t->name] = lib.contract().name;
        } else if (it->second.type != t) {
          error(loc, key,
                "tree leaf type " + q(t->name) + " is provided by both " + q(owner[t->name]) + " and " +
                    q(lib.contract().name));
        }
      }
    };
    for (const NodeSpec* n : order_)
      if (auto it = libraries_.find(n->id); it != libraries_.end())
        add(it->second, n->plugin_loc, node_key(n->id) + ".plugin");
    for (const auto& name : spec_.leaf_plugins) {
      const SourceLoc at{spec_.file.string(), 0, 0};
      try {
        if (registry_.locate(name).empty()) {
          error(at, "pipeline.leaf_plugins",
                "unknown plugin " + q(name) + "; available: " + join(registry_.available()));
          continue;
        }
        add(registry_.load(name), at, "pipeline.leaf_plugins");
      } catch (const std::exception& e) {
        error(at, "pipeline.leaf_plugins", e.what());
      }
    }
    return leaves;
  }

  void check_tree() {
    std::map<std::string, std::string> topics;
    if (spec_.tree.present) {
      const bt::LeafRegistry leaves = collect_leaves();
      bt::TreeRequirements req;
      for (auto& d : bt::check_tree(spec_.tree, leaves, &req, &spec_.blackboard)) {
        // A node without a usable `type` was already reported by the loader...
        auto it = spec_.tree.nodes.end();
        const std::string prefix = "tree.nodes.";
        if (d.key.rfind(prefix, 0) == 0 && d.key.size() > prefix.size() + 5 &&
            d.key.compare(d.key.size() - 5, 5, ".type") == 0)
          it = spec_.tree.nodes.find(d.key.substr(prefix.size(), d.key.size() - prefix.size() - 5));
        if (it != spec_.tree.nodes.end() && it->second.type.empty()) continue;
        // So was a missing or mistyped root.
        if (d.key == "tree.root" && spec_.tree.root.empty()) continue;
        out_.errors.push_back(std::move(d));
      }
      topics = req.outputs;
      topics.emplace(kStatusTopic, kStatusType);
      out_.tree_outputs = topics;
      out_.leaves = leaves;
      out_.tree_requirements = req;

      for (const auto& [source, loc] : req.subscriptions) check_subscription(source, loc, topics);
      for (const auto& use : req.services) check_service_use(use);
      for (const auto& call : req.calls) check_accepted_values(call, req);
    }

    for (const auto& ti : tree_inputs_) {
      const std::string key = node_key(ti.node->id) + ".inputs." + ti.input->port;
      const std::string ref = q("tree/" + ti.input->from_port);
      if (!spec_.tree.present) {
        error(ti.input->loc, key, ref + " is wired but the pipeline has no [tree]");
        continue;
      }
      auto it = topics.find(ti.input->from_port);
      if (it == topics.end()) {
        std::vector<std::string> names;
        for (const auto& [t, type] : topics) names.push_back(t);
        error(ti.input->loc, key,
              "the tree publishes no topic " + q(ti.input->from_port) + "; it publishes: " + join(names));
        continue;
      }
      if (!msg::types_compatible(it->second, ti.port->type))
        error(ti.input->loc, key,
              "type mismatch: " + ref + " produces " + q(it->second) + " but input " + q(ti.input->port) + " of " +
                  q(ti.node->id) + " takes " + q(ti.port->type));
    }
  }

  void check_subscription(const std::string& source, const SourceLoc& loc,
                          const std::map<std::string, std::string>& topics) {
    // The tree check records where a source is used, not by which node, so the key names
    // the source itself.
    const std::string key = "tree";
    const std::string what = "the tree waits on " + q(source) + ": ";
    auto ref = split_ref(source);
    if (!ref) {
      error(loc, key, what + "expected \"node_id/port\" or \"tree/<topic>\"");
      return;
    }
    if (ref->first == "tree") {
      if (!topics.count(ref->second)) error(loc, key, what + "the tree publishes no topic " + q(ref->second));
      return;
    }
    if (!node_exists(ref->first)) {
      error(loc, key, what + "unknown node " + q(ref->first) + "; nodes: " + node_list());
      return;
    }
    const Contract* c = contract_of(ref->first);
    if (c && !c->find_output(ref->second))
      error(loc, key,
            what + "node " + q(ref->first) + " (" + c->name + ") has no output " + q(ref->second) +
                "; outputs: " + names_of(c->outputs));
  }

  void check_service_use(const bt::TreeRequirements::ServiceUse& use) {
    const std::string key = "tree";
    const std::string what = "the tree calls " + q(use.service) + ": ";
    auto ref = split_ref(use.service);
    if (!ref) {
      error(use.loc, key, what + "expected \"node_id/service\"");
      return;
    }
    if (!node_exists(ref->first)) {
      error(use.loc, key, what + "unknown node " + q(ref->first) + "; nodes: " + node_list());
      return;
    }
    const Contract* c = contract_of(ref->first);
    if (!c) return;
    const ServiceSpec* offer = c->find_offer(ref->second);
    if (!offer) {
      error(use.loc, key,
            what + "node " + q(ref->first) + " (" + c->name + ") offers no service " + q(ref->second) +
                "; it offers: " + names_of(c->offers));
      return;
    }
    if (!msg::types_compatible(use.request_type, offer->request_type))
      error(use.loc, key,
            what + "request type mismatch: the tree sends " + q(use.request_type) + " but " + q(use.service) +
                " takes " + q(offer->request_type));
  }

  // A value the tree can put into a request, and how it gets there ("" for a literal in the
  // request itself).
  struct Sent {
    std::string value;
    std::string how;
  };

  static std::string loc_text(const SourceLoc& loc) {
    const std::string file = loc.file.empty() ? "" : fs::path(loc.file).filename().string();
    return file + (loc.line > 0 ? ":" + std::to_string(loc.line) : "");
  }

  // The string values `v` can take when the tree sends it: itself when it is a literal, and
  // for a whole "{key}" reference whatever the tree writes to that key where it can be known:
  // SetBlackboard values (followed on when they are references themselves), the values a
  // stored reply's field can take by its service's contract (`returns`), and [blackboard].
  // Unknown sources (text with references inside, plugin leaves, stored messages) add
  // nothing: this finds values that can be sent, it does not prove others cannot.
  void sent_values(const json& v, const bt::TreeRequirements& req, const std::string& how, int depth,
                   std::vector<Sent>& out) const {
    if (!v.is_string() || depth > 8) return;
    const std::string& s = v.get_ref<const std::string&>();
    if (s.find_first_of("{}") == std::string::npos) {
      out.push_back({s, how});
      return;
    }
    if (s.size() < 3 || s.front() != '{' || s.back() != '}') return;
    const std::string key = s.substr(1, s.size() - 2);
    if (key.find_first_of("{}") != std::string::npos) return;
    // The part of `key` below `prefix` ("" for the key itself), if `key` is at or below it.
    auto below = [&](const std::string& prefix) -> std::optional<std::string> {
      if (key == prefix) return std::string();
      if (key.size() > prefix.size() && key.compare(0, prefix.size(), prefix) == 0 && key[prefix.size()] == '.')
        return key.substr(prefix.size() + 1);
      return std::nullopt;
    };
    for (const auto& w : req.writes) {
      if (w.op != "set") continue;
      const auto rest = below(w.key);
      if (!rest) continue;
      if (const json* value = bt::walk(w.value, *rest))
        sent_values(
            *value, req,
            "{" + key + "} is set to " + value->dump() + " at " + loc_text(w.loc) + " (tree node " + w.node_id + ")",
            depth + 1, out);
    }
    for (const auto& c : req.calls) {
      if (c.store.empty()) continue;
      const auto rest = below(c.store);
      if (!rest || rest->empty()) continue;
      const auto ref = split_ref(c.service);
      const Contract* pc = ref ? contract_of(ref->first) : nullptr;
      const ServiceSpec* offer = pc ? pc->find_offer(ref->second) : nullptr;
      if (!offer || offer->returns.field != *rest) continue;
      for (const auto& r : offer->returns.values)
        out.push_back({r, "{" + key + "} can be \"" + r + "\", which " + q(c.service) + " (" + pc->name +
                              ") returns, stored at " + loc_text(c.loc) + " (tree node " + c.node_id + ")"});
    }
    if (const json* initial = bt::walk(spec_.blackboard, key); initial && initial != &spec_.blackboard)
      sent_values(*initial, req, "{" + key + "} starts as " + initial->dump() + " ([blackboard])", depth + 1, out);
  }

  void check_accepted_values(const bt::TreeRequirements::Call& call, const bt::TreeRequirements& req) {
    auto ref = split_ref(call.service);
    if (!ref) return;  // reported by check_service_use
    const Contract* c = contract_of(ref->first);
    const ServiceSpec* offer = c ? c->find_offer(ref->second) : nullptr;
    if (!offer || !offer->accepts.declared()) return;
    const std::string& path = offer->accepts.field;
    const json* value = bt::walk(call.body, path);
    if (!value) return;  // the request leaves the field out; the service decides what that means
    std::vector<Sent> sent;
    sent_values(*value, req, "", 0, sent);
    const std::string field = path.substr(path.rfind('.') == std::string::npos ? 0 : path.rfind('.') + 1);
    std::set<std::string> reported;
    for (const auto& s : sent) {
      if (offer->accepts.allows(s.value) || !reported.insert(s.value).second) continue;
      error(call.loc, "tree.nodes." + call.node_id + ".body." + path,
            "node " + q(ref->first) + " (" + c->name + ") cannot serve " + field + " \"" + s.value +
                "\", which the tree asks " + q(call.service) + " for here (tree node " + call.node_id +
                (s.how.empty() ? "" : "; " + s.how) + "); " + q(ref->second) + " accepts " + field + ": " +
                join(offer->accepts.values));
    }
  }

  struct TreeInput {
    const NodeSpec* node;
    const InputSpec* input;
    const PortSpec* port;
  };

  const PipelineSpec& spec_;
  PluginRegistry& registry_;
  ValidationResult& out_;
  std::vector<const NodeSpec*> order_;
  std::map<std::string, std::shared_ptr<const PluginLibrary>> libraries_;
  std::vector<TreeInput> tree_inputs_;
};

}  // namespace

ValidationResult validate(const PipelineSpec& spec, PluginRegistry& registry) {
  ValidationResult result;
  Validator(spec, registry, result).run();
  return result;
}

}  // namespace vita::core
