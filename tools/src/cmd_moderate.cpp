// `vita moderate`: screens lines from stdin with a moderation plugin, one JSON line each.
//
// The node is driven directly (create, configure, start, on_request per line, stop) with the
// SDK's recording Context (vita/testing.hpp) rather than through a pipeline. A pipeline would need a stdin
// sensor and a caller node, threads and sockets, and would make it hard to keep one output
// line per input line in order and to map failures to exit codes; calling the service in
// process gives exactly the request/reply the session makes, with the same plugin library
// and the same parameter checks (the pipeline validator's, below).
#include "common.hpp"

#include <vita/core/toml_util.hpp>

#include <vita/core/plugin_registry.hpp>
#include <vita/core/validator.hpp>
#include <vita/messages.hpp>
#include <vita/testing.hpp>

#include <spdlog/logger.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <toml++/toml.h>
#include <vita_toml_read/read.hpp>

#include <iostream>
#include <set>

namespace vita::cli {
namespace {

using namespace vita::core;
using nlohmann::json;
namespace fs = std::filesystem;

const char* kModerateHelp = R"(vita moderate [--config FILE]

Reads lines on standard input, checks each one with a moderation plugin (any plugin that
offers a `check` service, text -> record, as in docs/session-protocol.md) and prints one
JSON object per input line on standard output, in order:
  {"text": "...", "flagged": false, "categories": {"self_harm": 0.0, "violence": 0.0, ...}}
A line whose check failed is printed with "flagged": true and an "error" (fail closed).

Without --config: moderation.local with its default parameters. --config FILE is TOML:
  [moderation]
  plugin = "moderation.local"        # default; e.g. a cloud moderation plugin
  plugin_paths = ["plugins"]         # optional, relative to FILE, searched first
  log_level = "warn"                 # the plugin's log on stderr
  [moderation.params]                # the plugin's parameters (see `vita plugins`)
  threshold = 0.4
  thresholds = { self_harm = 0.3 }
Parameters are checked against the plugin's contract before anything is read; problems are
printed as FILE:LINE:COLUMN: error: KEY: MESSAGE.

Exit codes:
  0  every line was checked
  1  bad config file, plugin not found or refused, parameters rejected, or the plugin does
     not offer `check` (nothing is read from stdin)
  2  wrong command-line usage
  3  the check failed for at least one line (those lines carry "error")
)";

constexpr const char* kNodeId = "moderation";
constexpr const char* kDefaultPlugin = "moderation.local";
constexpr int kCheckFailed = 3;
const std::set<std::string> kModerationKeys = {"plugin", "plugin_paths", "log_level", "params"};
const std::set<std::string> kLogLevels = {"trace", "debug", "info", "warn", "error", "critical", "off"};

std::string join(const std::set<std::string>& items) {
  std::string out;
  for (const auto& i : items) out += (out.empty() ? "" : ", ") + i;
  return out;
}

// What the plugin sees of the host: the SDK's recording Context, with the plugin's log
// forwarded to stderr at the config's level. There is no bus here: what the node publishes is
// dropped after each line, and service calls answer not_connected, so a moderation plugin that
// needs other nodes says so.
CallResult not_connected(std::string_view service) {
  CallResult r;
  r.status = CallResult::Status::not_connected;
  r.error = "vita moderate runs the plugin alone; service '" + std::string(service) + "' is not wired";
  return r;
}

struct ModerationConfig {
  PipelineSpec spec;  // one node, so the pipeline validator checks plugin and parameters
  std::string log_level = "warn";
  Diagnostics errors;
};

ModerationConfig read_config(const std::string& file) {
  ModerationConfig c;
  NodeSpec node;
  node.id = kNodeId;
  node.plugin = kDefaultPlugin;
  auto error = [&](SourceLoc loc, std::string key, std::string message) {
    c.errors.push_back(Diagnostic{std::move(loc), std::move(key), std::move(message)});
  };
  if (!file.empty()) {
    const fs::path path = fs::absolute(file).lexically_normal();
    const std::string name = path.string();
    c.spec.file = path;
    node.loc = SourceLoc{name, 0, 0};
    if (!fs::is_regular_file(path)) {
      error(node.loc, "",
            fs::is_directory(path) ? "cannot read config file: it is a directory"
                                   : "cannot read config file: no such file");
      return c;
    }
    toml::table doc;
    try {
      doc = toml_read::parse_file(path, "config file");
    } catch (const toml_read::Error& e) {
      error(SourceLoc{e.file, e.line, e.column}, "", e.message);
      return c;
    }
    for (auto&& [k, v] : doc)
      if (k.str() != "moderation")
        error(config::loc_of(k.source(), name), std::string(k.str()), "unknown top-level key; allowed: moderation");
    const toml::node* m = doc.get("moderation");
    if (!m) {
      error(node.loc, "moderation", "missing table [moderation] (with plugin = \"...\" and [moderation.params])");
      return c;
    }
    const toml::table* t = m->as_table();
    if (!t) {
      error(config::loc_of(m->source(), name), "moderation", "expected a table [moderation], got " + config::shown(*m));
      return c;
    }
    node.loc = config::loc_of(t->source(), name);
    for (auto&& [k, v] : *t) {
      const std::string key(k.str());
      const std::string dotted = "moderation." + key;
      const SourceLoc at = config::loc_of(v.source(), name);
      if (!kModerationKeys.count(key)) {
        error(config::loc_of(k.source(), name), dotted, "unknown key; allowed: " + join(kModerationKeys));
      } else if (key == "plugin") {
        if (!v.is_string() || v.as_string()->get().empty())
          error(at, dotted, "expected a plugin name such as \"moderation.local\", got " + config::shown(v));
        else {
          node.plugin = v.as_string()->get();
          node.plugin_loc = at;
        }
      } else if (key == "log_level") {
        if (!v.is_string() || !kLogLevels.count(v.as_string()->get()))
          error(at, dotted, "expected one of " + join(kLogLevels) + ", got " + config::shown(v));
        else c.log_level = v.as_string()->get();
      } else if (key == "plugin_paths") {
        const toml::array* a = v.as_array();
        if (!a) {
          error(at, dotted, "expected an array of directories, got " + config::shown(v));
          continue;
        }
        for (auto&& d : *a) {
          if (!d.is_string()) {
            error(config::loc_of(d.source(), name), dotted, "expected a directory name, got " + config::shown(d));
            continue;
          }
          fs::path dir(d.as_string()->get());
          c.spec.plugin_paths.push_back((dir.is_absolute() ? dir : path.parent_path() / dir).lexically_normal());
        }
      } else if (key == "params") {
        const toml::table* params = v.as_table();
        if (!params) {
          error(at, dotted, "expected a table [moderation.params], got " + config::shown(v));
          continue;
        }
        for (auto&& [pk, pv] : *params)
          node.params[std::string(pk.str())] =
              ParamValue{config::to_json(pv), config::loc_of(pv.source(), name), path.parent_path()};
      }
    }
  }
  c.spec.nodes.push_back(std::move(node));
  return c;
}

// The validator speaks of pipeline nodes ("node[moderation].params.x"); here the keys are
// the config file's.
Diagnostic config_key(Diagnostic d) {
  const std::string prefix = std::string("node[") + kNodeId + "]";
  if (d.key.rfind(prefix, 0) == 0) d.key = "moderation" + d.key.substr(prefix.size());
  return d;
}

bool is_wiring(const Diagnostic& d) {
  // The node runs alone: its topics and called services are not this command's business.
  const std::string prefix = std::string("node[") + kNodeId + "].";
  return d.key.rfind(prefix + "inputs.", 0) == 0 || d.key.rfind(prefix + "calls.", 0) == 0;
}

std::string offers_of(const Contract& c) {
  std::string out;
  for (const auto& s : c.offers)
    out += (out.empty() ? "" : ", ") + s.name + " (" + s.request_type + " -> " + s.reply_type + ")";
  return out.empty() ? "no services" : out;
}

// Turns a `check` reply into the printed line; returns the error, if any.
std::string fill_line(const Message& reply, nlohmann::ordered_json& line) {
  if (reply.type != msg::Record::type_name) return "check replied with a '" + reply.type + "' message, not a record";
  const json fields = msg::Record::from_message(reply).fields;
  const auto flagged = fields.find("flagged");
  const auto categories = fields.find("categories");
  if (flagged == fields.end() || !flagged->is_boolean() || categories == fields.end() || !categories->is_object())
    return "check reply lacks 'flagged' (boolean) or 'categories' (object): " + fields.dump();
  line["flagged"] = *flagged;
  line["categories"] = *categories;
  const auto err = fields.find("error");
  if (err != fields.end() && !err->is_null()) {
    // The plugin answered, but its back-end failed (protocol: flagged unless fail_open).
    line["error"] = err->is_string() ? err->get<std::string>() : err->dump();
  }
  return {};
}

int cmd_moderate(const Args& args) {
  std::string config_file;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--config") {
      if (i + 1 >= args.size()) return usage_error("--config needs a file", kModerateHelp);
      if (!config_file.empty()) return usage_error("--config given twice", kModerateHelp);
      config_file = args[++i];
      if (config_file.empty()) return usage_error("--config needs a file", kModerateHelp);
    } else if (args[i].rfind("-", 0) == 0) {
      return usage_error("unknown option " + args[i], kModerateHelp);
    } else {
      return usage_error("vita moderate reads its lines from stdin; unexpected argument '" + args[i] + "'",
                         kModerateHelp);
    }
  }

  ModerationConfig cfg = read_config(config_file);
  if (!cfg.errors.empty()) {
    print_errors(cfg.errors);
    return kInvalid;
  }
  PluginRegistry registry(cfg.spec.plugin_paths);
  ValidationResult checked = validate(cfg.spec, registry);
  Diagnostics errors;
  for (auto& d : checked.errors)
    if (!is_wiring(d)) errors.push_back(config_key(std::move(d)));
  if (!errors.empty()) {
    print_errors(errors);
    return kInvalid;
  }
  const ResolvedNode& resolved = checked.nodes.at(kNodeId);
  const NodeSpec& node_spec = cfg.spec.nodes.front();
  const Contract& contract = resolved.library->contract();
  const std::string where = node_spec.loc.file.empty() ? "vita moderate" : node_spec.loc.file;
  const ServiceSpec* check = contract.find_offer("check");
  if (!check || (check->request_type != msg::Text::type_name && check->request_type != "any")) {
    std::cerr << where << ": error: moderation.plugin: plugin '" << contract.name
              << "' does not offer a 'check' service taking text; it offers: " << offers_of(contract) << "\n";
    return kInvalid;
  }

  std::shared_ptr<Node> node;
  vita::testing::RecordingContext ctx(contract, kNodeId);
  ctx.forward_logs(std::make_shared<spdlog::sinks::stderr_sink_mt>(), spdlog::level::from_str(cfg.log_level));
  ctx.answer = [](std::string_view service, const Message&) { return not_connected(service); };
  try {
    node = resolved.library->create_node();
  } catch (const std::exception& e) {
    std::cerr << where << ": error: moderation.plugin: " << e.what() << "\n";
    return kInvalid;
  }
  try {
    node->configure(resolved.params);
  } catch (const ConfigError& e) {
    SourceLoc at = node_spec.loc;
    if (auto it = node_spec.params.find(e.key()); it != node_spec.params.end()) at = it->second.loc;
    std::cerr << Diagnostic{at, "moderation.params." + e.key(), e.what()}.str() << "\n";
    return kInvalid;
  } catch (const std::exception& e) {
    std::cerr << where << ": error: moderation: plugin '" << contract.name << "': configure failed: " << e.what()
              << "\n";
    return kInvalid;
  }
  try {
    node->start(ctx);
  } catch (const std::exception& e) {
    std::cerr << where << ": error: moderation: plugin '" << contract.name << "': start failed: " << e.what() << "\n";
    return kInvalid;
  }

  int code = kOk;
  std::string text;
  while (ctx.stop_requests.empty() && std::getline(std::cin, text)) {
    if (!text.empty() && text.back() == '\r') text.pop_back();
    nlohmann::ordered_json line;  // text first, as a reader expects
    line["text"] = text;
    std::string failure;
    try {
      msg::Text request;
      request.text = text;
      failure = fill_line(node->on_request(ctx, "check", request.to_message()), line);
      ctx.reply_all();  // a call the check made is answered after it, as on the host
    } catch (const std::exception& e) {
      failure = std::string("check failed: ") + e.what();
    }
    if (!failure.empty()) {
      line["flagged"] = true;
      if (!line.contains("categories")) line["categories"] = nlohmann::ordered_json::object();
      line["error"] = failure;
    }
    if (line.contains("error")) code = kCheckFailed;
    // Invalid UTF-8 in the input must not end the run; it is shown replaced.
    std::cout << line.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace) << "\n" << std::flush;
    ctx.published.clear();  // nothing reads them; a long input must not grow the process
  }
  if (!ctx.stop_requests.empty()) ctx.log().info("plugin asked to stop: {}", ctx.stop_requests.front());
  ctx.begin_stop();
  ctx.cancel_held();
  try {
    node->stop(ctx);
  } catch (const std::exception& e) {
    ctx.log().warn("stop failed: {}", e.what());
  }
  return code;
}

const CommandRegistration registration({"moderate", "vita moderate [--config FILE]", kModerateHelp, &cmd_moderate});

}  // namespace
}  // namespace vita::cli
