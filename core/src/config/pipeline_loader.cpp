#include <vita/core/pipeline_loader.hpp>

#include <vita/core/toml_util.hpp>

#include <vita/contract.hpp>
#include <vita/core/plugin_registry.hpp>

#include <algorithm>
#include <map>
#include <optional>
#include <set>
#include <system_error>
#include <tuple>

namespace vita::core {

namespace fs = std::filesystem;
using nlohmann::json;
using config::loc_of;
using config::shown;
using config::to_json;

namespace {

const std::vector<std::string> kTopKeys = {"include", "pipeline", "blackboard", "node", "wire", "tree"};
const std::vector<std::string> kPipelineKeys = {"name",         "tick_hz",    "plugin_paths",     "transport",
                                                "tcp_host",     "on_failure", "stop_deadline_ms", "log_level",
                                                "leaf_plugins", "records",    "models",           "robot"};
const std::vector<std::string> kNodeKeys = {"id", "plugin", "log_level", "params", "inputs", "calls"};
const std::vector<std::string> kInputKeys = {"from", "queue", "policy"};
const std::vector<std::string> kTreeKeys = {"root", "nodes"};
const std::vector<std::string> kLogLevels = {"trace", "debug", "info", "warn", "error", "critical", "off"};
// Words with a meaning of their own in wiring ("tree/topic") and in --set keys.
const std::vector<std::string> kReservedIds = {"tree", "pipeline", "blackboard"};

// Each include is read by a recursive call; real pipelines include 3 or 4 deep.
constexpr std::size_t kMaxIncludeDepth = 32;

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& i : items) out += (out.empty() ? "" : ", ") + i;
  return out;
}

std::string qt(const std::string& s) { return json(s).dump(); }

bool contains(const std::vector<std::string>& list, std::string_view item) {
  return std::find(list.begin(), list.end(), item) != list.end();
}

// Node ids appear in "id/port" wiring and "id.param" overrides, so neither separator may
// be part of one.
bool valid_id(const std::string& id) {
  if (id.empty()) return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-';
  });
}

std::optional<std::pair<std::string, std::string>> split_wiring(const std::string& s) {
  const auto slash = s.find('/');
  if (slash == std::string::npos || slash == 0 || slash + 1 == s.size()) return std::nullopt;
  if (s.find('/', slash + 1) != std::string::npos) return std::nullopt;
  if (s.find_first_of(" \t") != std::string::npos) return std::nullopt;
  return std::make_pair(s.substr(0, slash), s.substr(slash + 1));
}

std::string loc_text(const SourceLoc& loc) { return toml_read::where(loc.file, loc.line, loc.column); }

fs::path normal_absolute(const fs::path& p) {
  std::error_code ec;
  fs::path abs = fs::weakly_canonical(fs::absolute(p, ec), ec);
  if (ec) abs = fs::absolute(p).lexically_normal();
  return abs;
}

// `include = ["vita:robots/console.toml"]` names a shipped config: the file under the first
// folder of installed_config_dirs() that has it. A prefix, not a search path, so a relative
// include means one file only, and a lab's missing file never turns into a shipped one.
constexpr std::string_view kShippedPrefix = "vita:";

bool names_shipped_config(const std::string& include) { return include.rfind(kShippedPrefix, 0) == 0; }

// Where "vita:" includes are found, the problem with `relative` when it may not be one.
std::string shipped_name_problem(const fs::path& relative) {
  if (relative.empty()) return "expected a file after \"vita:\", e.g. \"vita:robots/console.toml\"";
  if (relative.is_absolute()) return "expected a path relative to the installed configs folder after \"vita:\"";
  for (const auto& part : relative)
    if (part == "..") return "a \"vita:\" include may not leave the configs folder (\"..\")";
  return {};
}

// `include = ["../robots/{robot}.toml"]` takes the robot's name from `[pipeline] robot` or
// `--set pipeline.robot=NAME`. A name, not a path: it picks one file of the folder the
// include names, so a typo is reported with the names there, and no value reaches another
// folder.
constexpr std::string_view kRobotPlaceholder = "{robot}";

// The first "{...}" (or a lone brace) of an include name that is not {robot}; "" if none.
std::string unknown_placeholder(const std::string& name) {
  for (std::size_t at = name.find_first_of("{}"); at != std::string::npos; at = name.find_first_of("{}", at)) {
    if (name.compare(at, kRobotPlaceholder.size(), kRobotPlaceholder) == 0) {
      at += kRobotPlaceholder.size();
      continue;
    }
    const auto close = name.find('}', at);
    return name[at] == '{' && close != std::string::npos ? name.substr(at, close - at + 1) : name.substr(at, 1);
  }
  return {};
}

std::string with_robot(std::string name, const std::string& robot) {
  for (auto at = name.find(kRobotPlaceholder); at != std::string::npos; at = name.find(kRobotPlaceholder, at))
    name.replace(at, kRobotPlaceholder.size(), robot);
  return name;
}

// The robots an include pattern can name: the files of `dirs` whose names fit `file_pattern`
// ("{robot}.toml") around a valid name, sorted.
std::string robots_in(const std::vector<fs::path>& dirs, const std::string& file_pattern) {
  const auto first = file_pattern.find(kRobotPlaceholder);
  const auto last = file_pattern.rfind(kRobotPlaceholder);
  const std::string prefix = file_pattern.substr(0, first);
  const std::string suffix = file_pattern.substr(last + kRobotPlaceholder.size());
  std::set<std::string> names;
  for (const auto& dir : dirs) {
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string f = it->path().filename().string();
      if (f.size() <= prefix.size() + suffix.size() || f.compare(0, prefix.size(), prefix) != 0 ||
          f.compare(f.size() - suffix.size(), suffix.size(), suffix) != 0 || !it->is_regular_file(ec))
        continue;
      const std::string name = f.substr(prefix.size(), f.size() - prefix.size() - suffix.size());
      if (valid_id(name)) names.insert(name);
    }
  }
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  if (out.empty()) {
    out = "none in ";
    for (std::size_t i = 0; i < dirs.size(); ++i) out += (i ? ", " : "") + dirs[i].string();
  }
  return "robots: " + out;
}

// Where a value was written: the file (for messages) and its directory (for relative paths).
struct Origin {
  std::string file;
  fs::path dir;
  SourceLoc at(const toml::node& n) const { return loc_of(n.source(), file); }
  SourceLoc at(const toml::key& k) const { return loc_of(k.source(), file); }
};

class Loader {
 public:
  explicit Loader(LoadResult& result) : r_(result) {}

  // --set pipeline.robot=NAME, which {robot} takes before any file's [pipeline] robot: the
  // includes are resolved while the files are read, before the overrides are applied.
  void choose_robot(const std::vector<std::string>& overrides) {
    for (const auto& o : overrides) {
      const auto eq = o.find('=');
      if (eq == std::string::npos || o.substr(0, eq) != "pipeline.robot") continue;
      const toml::table holder = override_value(o.substr(eq + 1));
      const toml::node& v = *holder.get("v");
      robot_override_ = RobotChoice{v.is_string() ? v.as_string()->get() : "", SourceLoc{"--set " + o, 0, 0}};
      robot_override_->valid = v.is_string() && valid_id(robot_override_->name);
    }
  }

  void load(const fs::path& file, const SourceLoc* included_at) {
    const fs::path path = normal_absolute(file);
    if (!fs::is_regular_file(path)) {
      if (included_at)
        error(*included_at, "include",
              "included file " + qt(path.string()) + " does not exist (included from " + loc_text(*included_at) + ")");
      else
        error(SourceLoc{path.string(), 0, 0}, "",
              fs::is_directory(path) ? "cannot read pipeline file: it is a directory"
                                     : "cannot read pipeline file: no such file");
      return;
    }
    std::optional<toml::table> doc = parse(path, included_at);
    if (!doc) return;
    stack_.push_back(path);
    Origin origin{path.string(), path.parent_path()};
    robot_frames_.push_back(RobotFrame{robot_set_in(*doc, origin)});
    try {
      read_document(*doc, origin);
    } catch (const toml_read::TooDeep& e) {  // find_too_deep lets no such file through
      error(SourceLoc{path.string(), 0, 0}, "", e.what());
    }
    // A robot chosen where nothing uses it would look as if it had swapped the robot.
    const RobotFrame& frame = robot_frames_.back();
    if (frame.robot && frame.robot->valid && !frame.uses_robot)
      error(frame.robot->loc, "pipeline.robot", robot_unused(frame.robot->name));
    robot_frames_.pop_back();
    stack_.pop_back();
    done_.insert(path);
    r_.spec.files.push_back(path);
  }

  // The file within the limits of every TOML file, parsed; nullopt after reporting why not.
  std::optional<toml::table> parse(const fs::path& path, const SourceLoc* included_at) {
    try {
      return toml_read::parse_file(path, "pipeline file");
    } catch (const toml_read::Error& e) {
      const bool in_file = e.kind == toml_read::Error::Kind::syntax;  // the line says where it is
      const std::string from = included_at && !in_file ? " (included from " + loc_text(*included_at) + ")" : "";
      error(SourceLoc{e.file, e.line, e.column}, "", e.message + from);
      return std::nullopt;
    }
  }

  void read_document(const toml::table& doc, const Origin& origin) {
    if (const toml::node* inc = doc.get("include")) read_includes(*inc, origin);

    for (auto&& [key, value] : doc) {
      const std::string k(key.str());
      if (k == "include") continue;
      if (k == "pipeline") {
        if (auto* t = value.as_table()) read_pipeline(*t, origin);
        else error(origin.at(value), k, "expected a table [pipeline], got " + shown(value));
      } else if (k == "blackboard") {
        if (auto* t = value.as_table()) read_blackboard(*t, origin);
        else error(origin.at(value), k, "expected a table [blackboard], got " + shown(value));
      } else if (k == "node") {
        read_nodes(value, origin);
      } else if (k == "wire") {
        read_wires(value, origin);
      } else if (k == "tree") {
        if (auto* t = value.as_table()) read_tree(*t, origin);
        else error(origin.at(value), k, "expected a table [tree], got " + shown(value));
      } else {
        error(origin.at(key), k, "unknown top-level key; allowed: " + join(kTopKeys));
      }
    }
  }

  // Checks that need every file: the root may come from any of them.
  void finish() {
    // [wire.<id>] inputs join their node once every file is read, wherever it was defined.
    for (auto& w : wires_) {
      auto node =
          std::find_if(r_.spec.nodes.begin(), r_.spec.nodes.end(), [&](const NodeSpec& n) { return n.id == w.id; });
      if (node == r_.spec.nodes.end()) {
        error(w.loc, "wire." + w.id, "no node " + qt(w.id) + " to wire inputs into");
        continue;
      }
      for (auto& in : w.inputs.inputs) node->inputs.push_back(std::move(in));
    }
    const TreeSpec& tree = r_.spec.tree;
    if (tree.present && tree.root.empty() && !root_reported_)
      error(tree.loc, "tree.root", "missing required key 'root' (the id of a node in [tree.nodes])");
  }

  void check_robot_override() {
    if (robot_override_ && robot_override_->valid && !robot_override_->used)
      error(robot_override_->loc, "pipeline.robot", robot_unused(robot_override_->name));
  }

  void apply_overrides(const std::vector<std::string>& overrides) {
    for (const auto& o : overrides) {
      try {
        apply_override(o);
      } catch (const toml_read::TooDeep& e) {  // find_too_deep lets no such value through
        error(SourceLoc{"--set " + o, 0, 0}, "", e.what());
      }
    }
  }

 private:
  void error(SourceLoc loc, std::string key, std::string message) {
    r_.errors.push_back(Diagnostic{std::move(loc), std::move(key), std::move(message)});
  }

  // A --set value as the table {v = value}. "--set coach.voice=slt" must work without
  // shell-escaped quotes, so whatever is not a single TOML value is taken as the string it
  // reads as. The caller checks the nesting first where it reports it.
  static toml::table override_value(const std::string& text) {
    if (toml_read::find_too_deep("v = " + text)) return toml::table{{"v", text}};
    try {
      toml::table holder = toml::parse("v = " + text, std::string_view("--set"));
      if (holder.size() == 1 && holder.contains("v")) return holder;
    } catch (const toml::parse_error&) {
    }
    return toml::table{{"v", text}};
  }

  // Where {robot} gets its name: --set pipeline.robot, else the outermost file being read that
  // sets [pipeline] robot (an including file overrides its includes, as for every [pipeline]
  // key). A file beside this one (another include of the same parent) does not count.
  struct RobotChoice {
    std::string name;
    SourceLoc loc;
    bool valid = true;  // an invalid name is reported where [pipeline] is read, and not used
    bool used = false;
  };
  struct RobotFrame {
    std::optional<RobotChoice> robot;  // this file's own [pipeline] robot
    bool uses_robot = false;           // an include of this file or below it names {robot}
  };

  // A file's [pipeline] robot, read before its includes are.
  static std::optional<RobotChoice> robot_set_in(const toml::table& doc, const Origin& origin) {
    const toml::table* p = doc.get_as<toml::table>("pipeline");
    const toml::node* v = p ? p->get("robot") : nullptr;
    if (!v) return std::nullopt;
    RobotChoice c{v->is_string() ? v->as_string()->get() : "", origin.at(*v)};
    c.valid = v->is_string() && valid_id(c.name);
    return c;
  }

  static std::string robot_unused(const std::string& name) {
    return "robot " + qt(name) +
           " is chosen, but no include uses {robot}, so it would change nothing: this pipeline names its robot "
           "file directly (choose the robot by name with include = [\"../robots/{robot}.toml\"])";
  }

  // The robot `written` ("../robots/{robot}.toml") takes; null after reporting why there is
  // none (or when its name is invalid, which [pipeline] reports).
  const RobotChoice* robot_for(const std::string& written, const SourceLoc& at, const std::string& key,
                               const Origin& origin) {
    if (const std::string other = unknown_placeholder(written); !other.empty()) {
      error(at, key,
            "unknown placeholder " + qt(other) + " in " + qt(written) +
                "; the one an include may use is {robot}, the robot's name ([pipeline] robot)");
      return nullptr;
    }
    for (auto& f : robot_frames_) f.uses_robot = true;
    if (const auto slash = written.find_last_of('/');
        slash != std::string::npos && written.find(kRobotPlaceholder) < slash) {
      error(at, key,
            "{robot} may only stand in the file name of an include (\"../robots/{robot}.toml\"), got " + qt(written));
      return nullptr;
    }
    RobotChoice* chosen = robot_override_ ? &*robot_override_ : nullptr;
    for (auto f = robot_frames_.begin(); !chosen && f != robot_frames_.end(); ++f)
      if (f->robot) chosen = &*f->robot;
    if (!chosen) {
      error(at, key,
            qt(written) + " needs a robot: set [pipeline] robot = \"NAME\" in this file or in one that includes it, " +
                "or --set pipeline.robot=NAME (vita run --robot NAME); " +
                robots_in(robot_dirs(written, origin), file_pattern(written)));
      return nullptr;
    }
    chosen->used = true;
    return chosen->valid ? chosen : nullptr;
  }

  // The folders an include with {robot} picks its file from.
  static std::vector<fs::path> robot_dirs(const std::string& written, const Origin& origin) {
    if (!names_shipped_config(written)) return {(origin.dir / fs::path(written).parent_path()).lexically_normal()};
    std::vector<fs::path> dirs;
    const fs::path sub = fs::path(written.substr(kShippedPrefix.size())).parent_path();
    for (const auto& dir : installed_config_dirs()) dirs.push_back((dir / sub).lexically_normal());
    return dirs;
  }
  static std::string file_pattern(const std::string& written) {
    const auto slash = written.find_last_of("/:");
    return slash == std::string::npos ? written : written.substr(slash + 1);
  }

  void unknown_robot(const RobotChoice& robot, const std::string& written, const SourceLoc& at,
                     const std::string& looked, const Origin& origin) {
    error(robot.loc, "pipeline.robot",
          "unknown robot " + qt(robot.name) + ": " + looked + " (included at " + loc_text(at) + " as " + qt(written) +
              "); " + robots_in(robot_dirs(written, origin), file_pattern(written)));
  }

  // Checks a format value against a ParamSpec so the texts match those of node parameters.
  std::optional<json> checked(const toml::node& v, const ParamSpec& spec, const SourceLoc& loc,
                              const std::string& key) {
    json j = to_json(v);
    std::string problem = check_param(spec, j);
    if (!problem.empty()) {
      error(loc, key, problem);
      return std::nullopt;
    }
    return j;
  }

  static ParamSpec spec_of(ParamType type) {
    ParamSpec s;
    s.type = type;
    return s;
  }
  static ParamSpec choice_of(const std::vector<std::string>& choices) {
    ParamSpec s = spec_of(ParamType::string);
    s.choices = choices;
    return s;
  }

  void read_includes(const toml::node& inc, const Origin& origin) {
    std::vector<const toml::node*> entries;
    if (inc.is_string()) {
      entries.push_back(&inc);
    } else if (auto* arr = inc.as_array()) {
      for (auto&& e : *arr) entries.push_back(&e);
    } else {
      error(origin.at(inc), "include", "expected a list of file names, got " + shown(inc));
      return;
    }
    for (std::size_t i = 0; i < entries.size(); ++i) {
      const toml::node& e = *entries[i];
      const SourceLoc at = origin.at(e);
      const std::string key = "include[" + std::to_string(i) + "]";
      if (!e.is_string()) {
        error(at, key, "expected a file name, got " + shown(e));
        continue;
      }
      const std::string written = e.as_string()->get();
      std::string name = written;
      const RobotChoice* robot = nullptr;
      if (written.find_first_of("{}") != std::string::npos) {
        robot = robot_for(written, at, key, origin);
        if (!robot) continue;
        name = with_robot(written, robot->name);
      }
      fs::path target;
      if (names_shipped_config(name)) {
        const fs::path relative = fs::path(name.substr(kShippedPrefix.size())).lexically_normal();
        if (const std::string problem = shipped_name_problem(relative); !problem.empty()) {
          error(at, key, problem + ", got " + qt(name));
          continue;
        }
        std::string looked;
        for (const auto& dir : installed_config_dirs()) {
          if (target.empty() && fs::is_regular_file(dir / relative)) target = normal_absolute(dir / relative);
          looked += (looked.empty() ? "" : ", ") + dir.string();
        }
        if (target.empty()) {
          if (robot) unknown_robot(*robot, written, at, "looked for " + qt(name) + " in " + looked, origin);
          else
            error(at, key,
                  "included file " + qt(name) + " not found in the installed configs (looked in " +
                      (looked.empty() ? std::string("no folder") : looked) + "; VITA_CONFIG_PATH adds folders)");
          continue;
        }
      } else {
        target = normal_absolute(origin.dir / fs::path(name));
      }
      auto cyc = std::find(stack_.begin(), stack_.end(), target);
      if (cyc != stack_.end()) {
        if (cyc + 1 == stack_.end()) {
          error(at, key, "the file includes itself");
        } else {
          std::string chain;
          for (auto it = cyc; it != stack_.end(); ++it) chain += it->filename().string() + " -> ";
          error(at, key, "include cycle: " + chain + target.filename().string() + " (" + target.string() + ")");
        }
        continue;
      }
      // A file reached twice without a cycle (a diamond) is read once: reading it again
      // would only turn its nodes into duplicates of themselves.
      if (done_.count(target)) continue;
      if (stack_.size() > kMaxIncludeDepth) {
        error(at, key,
              "includes nested more than " + std::to_string(kMaxIncludeDepth) +
                  " deep: " + stack_.front().filename().string() + " -> ... -> " + stack_.back().filename().string() +
                  " -> " + target.filename().string());
        continue;
      }
      SourceLoc from = at;
      if (!fs::is_regular_file(target) && robot) {
        unknown_robot(*robot, written, at, "no file " + target.string(), origin);
        continue;
      }
      if (!fs::is_regular_file(target)) {
        error(at, key,
              "included file " + qt(e.as_string()->get()) + " not found (resolved to " + target.string() +
                  ", included from " + loc_text(at) + ")");
        continue;
      }
      load(target, &from);
    }
  }

  // Shared by [pipeline] in files and "pipeline.key=value" overrides. False when the key is
  // not one of the format's.
  bool pipeline_key(const std::string& k, const toml::node& v, const SourceLoc& loc, const fs::path& base_dir) {
    PipelineSpec& s = r_.spec;
    const std::string key = "pipeline." + k;
    if (k == "name") {
      if (auto j = checked(v, spec_of(ParamType::string), loc, key)) s.name = j->get<std::string>();
    } else if (k == "tick_hz") {
      // See docs/pipeline-format.md for why these bounds.
      ParamSpec spec = spec_of(ParamType::number);
      spec.range(0.1, 10000);
      if (auto j = checked(v, spec, loc, key)) s.tick_hz = j->get<double>();
    } else if (k == "plugin_paths" || k == "leaf_plugins") {
      if (auto j = checked(v, spec_of(ParamType::string_list), loc, key)) {
        if (k == "leaf_plugins") {
          s.leaf_plugins = j->get<std::vector<std::string>>();
        } else {
          // Every file brings the directories of its own plugins (a robot file, a lab's
          // include), so the lists add up in the order the files are read.
          for (const auto& p : *j) {
            const fs::path dir = (base_dir / p.get<std::string>()).lexically_normal();
            if (std::find(s.plugin_paths.begin(), s.plugin_paths.end(), dir) == s.plugin_paths.end())
              s.plugin_paths.push_back(dir);
          }
        }
      }
    } else if (k == "records" || k == "models") {
      if (auto j = checked(v, spec_of(ParamType::path), loc, key)) {
        if (j->get<std::string>().empty()) error(loc, key, "expected a directory, got \"\"");
        else (k == "records" ? s.records_dir : s.models_dir) = (base_dir / j->get<std::string>()).lexically_normal();
      }
    } else if (k == "transport") {
      if (auto j = checked(v, choice_of({"inproc", "ipc", "tcp"}), loc, key)) {
        const auto t = j->get<std::string>();
        s.transport = t == "tcp" ? Transport::tcp : t == "ipc" ? Transport::ipc : Transport::inproc;
      }
    } else if (k == "tcp_host") {
      if (auto j = checked(v, spec_of(ParamType::string), loc, key)) s.tcp_host = j->get<std::string>();
    } else if (k == "on_failure") {
      if (auto j = checked(v, choice_of({"stop", "continue"}), loc, key))
        s.on_failure = j->get<std::string>() == "stop" ? FailurePolicy::stop : FailurePolicy::continue_running;
    } else if (k == "stop_deadline_ms") {
      ParamSpec spec = spec_of(ParamType::integer);
      spec.range(0, 600000);
      if (auto j = checked(v, spec, loc, key)) s.stop_deadline_ms = j->get<int>();
    } else if (k == "log_level") {
      if (auto j = checked(v, choice_of(kLogLevels), loc, key)) s.log_level = j->get<std::string>();
    } else if (k == "robot") {
      // Used while the includes are read (robot_set_in, choose_robot); here only checked.
      if (auto j = checked(v, spec_of(ParamType::string), loc, key); j && !valid_id(j->get<std::string>()))
        error(loc, key,
              "expected a robot name (letters, digits, '_' or '-': a robot file of the folder an include names with "
              "{robot}, e.g. \"console\"), got " +
                  qt(j->get<std::string>()));
    } else {
      return false;
    }
    return true;
  }

  void read_pipeline(const toml::table& t, const Origin& origin) {
    for (auto&& [key, value] : t) {
      const std::string k(key.str());
      if (!pipeline_key(k, value, origin.at(value), origin.dir))
        error(origin.at(key), "pipeline." + k, "unknown key; allowed: " + join(kPipelineKeys));
    }
  }

  void read_blackboard(const toml::table& t, const Origin& origin) {
    for (auto&& [key, value] : t) {
      const std::string k(key.str());
      r_.spec.blackboard[k] = to_json(value);
      r_.spec.blackboard_locs[k] = origin.at(value);
    }
  }

  void read_nodes(const toml::node& value, const Origin& origin) {
    const toml::array* arr = value.as_array();
    if (!arr || !arr->is_array_of_tables()) {
      error(origin.at(value), "node", "expected an array of tables ([[node]] sections), got " + shown(value));
      return;
    }
    std::size_t index = 0;
    for (auto&& n : *arr) read_node(*n.as_table(), index++, origin);
  }

  void read_node(const toml::table& t, std::size_t index, const Origin& origin) {
    NodeSpec n;
    n.loc = origin.at(t);
    std::string prefix = "node[" + std::to_string(index) + "]";
    bool id_ok = false;

    if (const toml::node* id = t.get("id")) {
      if (!id->is_string()) {
        error(origin.at(*id), prefix + ".id", "expected string, got " + shown(*id));
      } else {
        n.id = id->as_string()->get();
        if (!valid_id(n.id)) {
          error(origin.at(*id), prefix + ".id", "expected a name of letters, digits, '_' or '-', got " + qt(n.id));
        } else if (contains(kReservedIds, n.id)) {
          error(origin.at(*id), prefix + ".id", qt(n.id) + " is reserved; choose another id");
        } else {
          id_ok = true;
          prefix = "node[" + n.id + "]";
        }
      }
    } else {
      error(n.loc, prefix,
            "missing required key 'id' ([[node]] number " + std::to_string(index + 1) + " in this file)");
    }

    if (id_ok) {
      auto [it, fresh] = node_defs_.emplace(n.id, origin.at(*t.get("id")));
      if (!fresh) {
        error(origin.at(*t.get("id")), prefix + ".id",
              "duplicate node id " + qt(n.id) + " (first defined at " + loc_text(it->second) + ")");
        id_ok = false;
      }
    }

    if (const toml::node* plugin = t.get("plugin")) {
      n.plugin_loc = origin.at(*plugin);
      if (!plugin->is_string() || plugin->as_string()->get().empty())
        error(n.plugin_loc, prefix + ".plugin", "expected a plugin name (string), got " + shown(*plugin));
      else n.plugin = plugin->as_string()->get();
    } else {
      error(n.loc, prefix, "missing required key 'plugin'");
    }

    for (auto&& [key, value] : t) {
      const std::string k(key.str());
      const std::string dotted = prefix + "." + k;
      if (k == "id" || k == "plugin") continue;
      if (k == "log_level") {
        if (auto j = checked(value, choice_of(kLogLevels), origin.at(value), dotted))
          n.log_level = j->get<std::string>();
      } else if (k == "params") {
        const toml::table* p = value.as_table();
        if (!p) {
          error(origin.at(value), dotted, "expected a table of parameters, got " + shown(value));
          continue;
        }
        for (auto&& [pk, pv] : *p) n.params[std::string(pk.str())] = ParamValue{to_json(pv), origin.at(pv), origin.dir};
      } else if (k == "inputs") {
        read_inputs(value, n, dotted, origin);
      } else if (k == "calls") {
        read_calls(value, n, dotted, origin);
      } else {
        error(origin.at(key), dotted, "unknown key; allowed: " + join(kNodeKeys));
      }
    }
    // A duplicate is still reported field by field above but is not kept: the first
    // definition is the one everything else refers to.
    if (id_ok) r_.spec.nodes.push_back(std::move(n));
  }

  // [wire.<node_id>] port = "node_id/port": inputs of a node defined in another file, so a
  // robot or sensor file wires its outputs into the shared session nodes.
  void read_wires(const toml::node& value, const Origin& origin) {
    const toml::table* t = value.as_table();
    if (!t) {
      error(origin.at(value), "wire", "expected tables [wire.<node_id>] of inputs, got " + shown(value));
      return;
    }
    for (auto&& [key, v] : *t) {
      Wire w;
      w.id = std::string(key.str());
      w.loc = origin.at(v);
      read_inputs(v, w.inputs, "wire." + w.id, origin);
      wires_.push_back(std::move(w));
    }
  }

  void read_inputs(const toml::node& value, NodeSpec& n, const std::string& dotted, const Origin& origin) {
    const toml::table* t = value.as_table();
    if (!t) {
      error(origin.at(value), dotted, "expected a table { port = \"node_id/port\" }, got " + shown(value));
      return;
    }
    for (auto&& [key, v] : *t) {
      const std::string port(key.str());
      // An array fans several producers into one port (a recorder of many streams).
      if (const toml::array* sources = v.as_array()) {
        if (sources->empty()) error(origin.at(v), dotted + "." + port, "expected at least one \"node_id/port\"");
        for (std::size_t i = 0; i < sources->size(); ++i)
          read_one_input(*sources->get(i), port, dotted + "." + port + "[" + std::to_string(i) + "]", n, origin);
      } else {
        read_one_input(v, port, dotted + "." + port, n, origin);
      }
    }
  }

  void read_one_input(const toml::node& v, const std::string& port, const std::string& ikey, NodeSpec& n,
                      const Origin& origin) {
    InputSpec in;
    in.port = port;
    in.loc = origin.at(v);
    const toml::node* from = &v;
    if (const toml::table* opts = v.as_table()) {
      from = opts->get("from");
      if (!from) {
        error(in.loc, ikey, "missing required key 'from' (\"node_id/port\")");
      }
      for (auto&& [opt_key, ov] : *opts) {
        const std::string o(opt_key.str());
        if (o == "from") continue;
        if (o == "queue") {
          ParamSpec q = spec_of(ParamType::integer);
          q.range(1, 1000000);
          if (auto j = checked(ov, q, origin.at(ov), ikey + ".queue")) in.queue_size = j->get<std::size_t>();
        } else if (o == "policy") {
          if (auto j = checked(ov, choice_of({"drop_oldest", "block"}), origin.at(ov), ikey + ".policy"))
            in.policy = j->get<std::string>() == "block" ? QueuePolicy::block : QueuePolicy::drop_oldest;
        } else {
          error(origin.at(opt_key), ikey + "." + o, "unknown key; allowed: " + join(kInputKeys));
        }
      }
    }
    if (from) {
      const SourceLoc at = origin.at(*from);
      auto w = from->is_string() ? split_wiring(from->as_string()->get()) : std::nullopt;
      if (!w) {
        error(at, ikey, "expected \"node_id/port\", got " + shown(*from));
      } else {
        in.from_node = w->first;
        in.from_port = w->second;
      }
    }
    // Kept even when badly written (then with an empty producer): it is still the port the
    // author meant to wire, so validation must not also call it unwired.
    n.inputs.push_back(std::move(in));
  }

  void read_calls(const toml::node& value, NodeSpec& n, const std::string& dotted, const Origin& origin) {
    const toml::table* t = value.as_table();
    if (!t) {
      error(origin.at(value), dotted, "expected a table { service = \"node_id/service\" }, got " + shown(value));
      return;
    }
    for (auto&& [key, v] : *t) {
      CallSpec c;
      c.service = std::string(key.str());
      c.loc = origin.at(v);
      auto w = v.is_string() ? split_wiring(v.as_string()->get()) : std::nullopt;
      if (!w) {
        error(c.loc, dotted + "." + c.service, "expected \"node_id/service\", got " + shown(v));
      } else {
        c.to_node = w->first;
        c.to_service = w->second;
      }
      // Kept even when malformed (empty to_node), like inputs.
      n.calls.push_back(std::move(c));
    }
  }

  void read_tree(const toml::table& t, const Origin& origin) {
    TreeSpec& tree = r_.spec.tree;
    if (!tree.present) tree.loc = origin.at(t);
    tree.present = true;
    for (auto&& [key, value] : t) {
      const std::string k(key.str());
      if (k == "root") {
        if (!value.is_string() || value.as_string()->get().empty()) {
          error(origin.at(value), "tree.root", "expected the id of a node in [tree.nodes], got " + shown(value));
          root_reported_ = true;
        } else {
          tree.root = value.as_string()->get();
          tree.loc = origin.at(value);
        }
      } else if (k == "nodes") {
        const toml::table* nodes = value.as_table();
        if (!nodes) {
          error(origin.at(value), "tree.nodes", "expected a table of [tree.nodes.<id>] sections, got " + shown(value));
          continue;
        }
        for (auto&& [nk, nv] : *nodes) {
          const std::string id(nk.str());
          if (const toml::table* nt = nv.as_table()) read_tree_node(id, *nt, "tree.nodes." + id, origin);
          else error(origin.at(nv), "tree.nodes." + id, "expected a table with a 'type', got " + shown(nv));
        }
      } else {
        error(origin.at(key), "tree." + k, "unknown key; allowed: " + join(kTreeKeys));
      }
    }
  }

  // Returns false when the node could not be registered (a duplicate id), so a parent does
  // not list it twice.
  bool read_tree_node(const std::string& id, const toml::table& t, const std::string& dotted, const Origin& origin) {
    TreeNodeSpec n;
    n.id = id;
    n.loc = origin.at(t);
    if (const toml::node* type = t.get("type")) {
      if (!type->is_string() || type->as_string()->get().empty())
        error(origin.at(*type), dotted + ".type", "expected a node type name (string), got " + shown(*type));
      else n.type = type->as_string()->get();
    } else {
      error(n.loc, dotted, "missing required key 'type'");
    }

    const toml::node* children = t.get("children");
    const toml::node* child = t.get("child");
    if (children && child) error(origin.at(*child), dotted + ".child", "use either 'children' or 'child', not both");

    auto add_child = [&](const toml::node& c, std::size_t index, const std::string& ckey) {
      if (c.is_string() && !c.as_string()->get().empty()) {
        n.children.push_back(c.as_string()->get());
      } else if (const toml::table* inl = c.as_table()) {
        const std::string cid = id + "[" + std::to_string(index) + "]";
        if (read_tree_node(cid, *inl, ckey, origin)) n.children.push_back(cid);
      } else {
        error(origin.at(c), ckey, "expected a node id or an inline table { type = ... }, got " + shown(c));
      }
    };
    if (children) {
      if (const toml::array* arr = children->as_array()) {
        for (std::size_t i = 0; i < arr->size(); ++i)
          add_child(*arr->get(i), i, dotted + ".children[" + std::to_string(i) + "]");
      } else {
        error(origin.at(*children), dotted + ".children",
              "expected a list of node ids or inline tables, got " + shown(*children));
      }
    } else if (child) {
      add_child(*child, 0, dotted + ".child");
    }

    // type/children/child are not arguments, but their positions are what the tree check
    // points at when it finds an unknown type or child.
    for (auto&& [key, value] : t) {
      const std::string k(key.str());
      n.arg_locs[k] = origin.at(value);
      if (k == "type" || k == "children" || k == "child") continue;
      n.args[k] = to_json(value);
    }

    auto [it, fresh] = tree_defs_.emplace(id, n.loc);
    if (!fresh) {
      error(n.loc, dotted, "duplicate tree node id " + qt(id) + " (first defined at " + loc_text(it->second) + ")");
      return false;
    }
    r_.spec.tree.nodes[id] = std::move(n);
    return true;
  }

  void apply_override(const std::string& o) {
    const SourceLoc at{"--set " + o, 0, 0};
    const auto eq = o.find('=');
    const std::string lhs = eq == std::string::npos ? o : o.substr(0, eq);
    const auto dot = lhs.find('.');
    if (eq == std::string::npos || dot == std::string::npos || dot == 0 || dot + 1 == lhs.size()) {
      error(at, lhs, "expected node_id.param=value, pipeline.key=value or blackboard.key=value");
      return;
    }
    const std::string scope = lhs.substr(0, dot);
    const std::string name = lhs.substr(dot + 1);
    const std::string text = o.substr(eq + 1);

    if (toml_read::find_too_deep("v = " + text)) {
      error(at, lhs, toml_read::too_deep_message());
      return;
    }
    const toml::table holder = override_value(text);
    const toml::node& v = *holder.get("v");

    if (scope == "pipeline") {
      if (!pipeline_key(name, v, at, fs::current_path()))
        error(at, lhs, "unknown pipeline key " + qt(name) + "; allowed: " + join(kPipelineKeys));
    } else if (scope == "blackboard") {
      r_.spec.blackboard[name] = to_json(v);
      r_.spec.blackboard_locs[name] = at;
    } else {
      auto it =
          std::find_if(r_.spec.nodes.begin(), r_.spec.nodes.end(), [&](const NodeSpec& n) { return n.id == scope; });
      if (it == r_.spec.nodes.end()) {
        std::vector<std::string> ids;
        for (const auto& n : r_.spec.nodes) ids.push_back(n.id);
        error(at, lhs,
              "unknown node " + qt(scope) + " in --set; nodes: " + (ids.empty() ? "(none)" : join(ids)) +
                  " (or pipeline.*, blackboard.*)");
        return;
      }
      it->params[name] = ParamValue{to_json(v), at, fs::current_path()};
    }
  }

  LoadResult& r_;
  std::vector<fs::path> stack_;
  std::vector<RobotFrame> robot_frames_;  // one per file in stack_
  std::optional<RobotChoice> robot_override_;
  std::set<fs::path> done_;
  std::map<std::string, SourceLoc> node_defs_;
  std::map<std::string, SourceLoc> tree_defs_;
  struct Wire {
    std::string id;
    SourceLoc loc;
    NodeSpec inputs;  // only its inputs are used
  };
  std::vector<Wire> wires_;
  bool root_reported_ = false;
};

}  // namespace

std::vector<fs::path> installed_config_dirs() {
  std::vector<fs::path> dirs = paths_from_env("VITA_CONFIG_PATH");
  const fs::path data = PluginRegistry::installed_data_dir();
  if (!data.empty()) dirs.push_back(data / "configs");
  return dirs;
}

LoadResult load_pipeline(const fs::path& file, const std::vector<std::string>& overrides) {
  LoadResult result;
  result.spec.file = normal_absolute(file);
  Loader loader(result);
  loader.choose_robot(overrides);
  loader.load(file, nullptr);
  loader.finish();
  loader.check_robot_override();
  // toml++ tables keep keys sorted, not in file order; users read errors top to bottom.
  auto rank = [&](const Diagnostic& d) {
    const auto& files = result.spec.files;
    auto it = std::find(files.begin(), files.end(), fs::path(d.loc.file));
    return std::make_tuple(static_cast<std::size_t>(it - files.begin()), d.loc.line, d.loc.column);
  };
  std::stable_sort(result.errors.begin(), result.errors.end(),
                   [&](const Diagnostic& a, const Diagnostic& b) { return rank(a) < rank(b); });
  loader.apply_overrides(overrides);
  return result;
}

}  // namespace vita::core
