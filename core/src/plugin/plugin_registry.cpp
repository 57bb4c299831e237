#include <vita/core/plugin_registry.hpp>

#include <vita/core/diagnostics.hpp>

#include <boost/dll/runtime_symbol_info.hpp>
#include <boost/dll/shared_library.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <set>
#include <sstream>
#include <system_error>

namespace fs = std::filesystem;

namespace vita::core {

namespace {

constexpr std::string_view kPrefix = "vita-";
constexpr std::string_view kSuffix = ".so";

std::string quoted(const fs::path& p) { return "'" + p.string() + "'"; }

std::string hex(std::uint32_t value) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", value);
  return buf;
}

std::string join(const std::vector<std::string>& items, const char* sep) {
  std::string out;
  for (const auto& item : items) {
    if (!out.empty()) out += sep;
    out += item;
  }
  return out;
}

// Boost.DLL 1.74 folds dlerror()'s text into what() as "... (dlerror system message: X): ...";
// X is the useful part (e.g. "invalid ELF header"), the rest is Boost's own wording.
std::string load_failure_reason(const std::exception& e) {
  const std::string what = e.what();
  const std::string marker = "(dlerror system message: ";
  const auto begin = what.find(marker);
  if (begin == std::string::npos) return what;
  const auto start = begin + marker.size();
  const auto end = what.rfind(')');
  if (end == std::string::npos || end < start) return what.substr(start);
  return what.substr(start, end - start);
}

// Plugin names come from pipeline files; a name that is not a plain file name component
// must not reach outside the search directories.
bool plausible_plugin_name(const std::string& name) {
  return !name.empty() && name.find('/') == std::string::npos && name != "." && name != "..";
}

bool is_library_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);  // follows symlinks
}

}  // namespace

std::string plugin_name_from_file(const fs::path& file) {
  const std::string name = file.filename().string();
  if (name.size() <= kPrefix.size() + kSuffix.size()) return {};
  if (name.compare(0, kPrefix.size(), kPrefix) != 0) return {};
  if (name.compare(name.size() - kSuffix.size(), kSuffix.size(), kSuffix) != 0) return {};
  return name.substr(kPrefix.size(), name.size() - kPrefix.size() - kSuffix.size());
}

std::string plugin_file_name(const std::string& plugin) { return std::string(kPrefix) + plugin + std::string(kSuffix); }

std::vector<fs::path> paths_from_env(const char* variable) {
  std::vector<fs::path> out;
  const char* env = std::getenv(variable);
  if (env == nullptr) return out;
  std::string_view rest = env;
  while (true) {
    const auto colon = rest.find(':');
    if (colon != 0 && !rest.empty()) out.emplace_back(std::string(rest.substr(0, colon)));
    if (colon == std::string_view::npos) break;
    rest.remove_prefix(colon + 1);
  }
  return out;
}

fs::path plugin_data_dir(const fs::path& library, const std::string& plugin) {
  return (library.parent_path() / VITA_PLUGIN_TO_DATA_DIR / plugin).lexically_normal();
}

std::vector<const LeafType*> PluginLibrary::leaf_types() const {
  std::vector<const LeafType*> out;
  if (descriptor_->leaves == nullptr) return out;
  out.reserve(descriptor_->leaf_count);
  for (std::size_t i = 0; i < descriptor_->leaf_count; ++i) out.push_back(&descriptor_->leaves[i]);
  return out;
}

std::shared_ptr<Node> PluginLibrary::create_node() const {
  if (descriptor_->create == nullptr) {
    throw Error("plugin library " + quoted(path_) + " (" + contract().name + ") provides only tree leaves, no node");
  }
  Node* raw = nullptr;
  try {
    raw = descriptor_->create();
  } catch (const std::exception& e) {
    throw Error("plugin library " + quoted(path_) + ": constructing " + contract().name + " threw: " + e.what());
  } catch (...) {
    throw Error("plugin library " + quoted(path_) + ": constructing " + contract().name +
                " threw a non-standard exception");
  }
  if (raw == nullptr) {
    throw Error("plugin library " + quoted(path_) + ": create() for " + contract().name + " returned null");
  }
  // The node's code lives in the library: the deleter keeps the library mapped until the
  // node is gone, and frees it with the plugin's own destroy (its allocator, its delete).
  auto destroy = descriptor_->destroy;
  std::shared_ptr<void> handle = handle_;
  return std::shared_ptr<Node>(raw, [destroy, handle](Node* node) { destroy(node); });
}

PluginRegistry::PluginRegistry(std::vector<fs::path> extra_paths) {
  auto add = [this](fs::path p) {
    if (p.empty()) return;
    for (const auto& existing : paths_) {
      if (existing == p) return;
    }
    paths_.push_back(std::move(p));
  };
  for (auto& p : extra_paths) add(std::move(p));
  for (auto& p : paths_from_env("VITA_PLUGIN_PATH")) add(std::move(p));
  const fs::path installed = install_dir();
  if (!installed.empty()) add(installed);
}

namespace {

// A folder of the install `vita` runs from, by its path relative to bin/ (CMake's install
// dirs, so lib/<triplet> on Debian); empty when the program's location is unknown.
fs::path beside_program(const char* relative) {
  std::error_code ec;
  const fs::path exe = boost::dll::program_location(ec);
  if (ec || exe.empty()) return {};
  return (exe.parent_path() / relative).lexically_normal();
}

}  // namespace

fs::path PluginRegistry::install_dir() { return beside_program(VITA_BIN_TO_PLUGIN_DIR); }

fs::path PluginRegistry::installed_data_dir() { return beside_program(VITA_BIN_TO_DATA_DIR); }

std::vector<std::string> PluginRegistry::available() const {
  std::set<std::string> names;
  for (const auto& dir : paths_) {
    std::error_code ec;
    fs::directory_iterator it(dir, ec);
    if (ec) continue;  // a missing search directory is normal (e.g. no install yet)
    for (const auto& entry : it) {
      const std::string name = plugin_name_from_file(entry.path());
      if (!name.empty() && is_library_file(entry.path())) names.insert(name);
    }
  }
  return {names.begin(), names.end()};
}

fs::path PluginRegistry::locate(const std::string& plugin) const {
  if (!plausible_plugin_name(plugin)) return {};
  const std::string file = plugin_file_name(plugin);
  for (const auto& dir : paths_) {
    fs::path candidate = dir / file;
    if (is_library_file(candidate)) return candidate;
  }
  return {};
}

std::shared_ptr<const PluginLibrary> PluginRegistry::load(const std::string& plugin) {
  const fs::path file = locate(plugin);
  if (file.empty()) {
    std::vector<std::string> dirs;
    for (const auto& p : paths_) dirs.push_back(p.string());
    const auto names = available();
    throw Error("plugin '" + plugin + "' not found in " +
                (dirs.empty() ? std::string("(no search paths)") : join(dirs, ", ")) + " (looked for " +
                plugin_file_name(plugin) +
                "); available: " + (names.empty() ? std::string("(none)") : join(names, ", ")));
  }
  return load_file(file);
}

std::shared_ptr<const PluginLibrary> PluginRegistry::load_file(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) throw Error("plugin library " + quoted(file) + " does not exist");
  fs::path canonical = fs::canonical(file, ec);
  if (ec) canonical = fs::absolute(file);
  const std::string key = canonical.string();
  if (auto it = loaded_.find(key); it != loaded_.end()) return it->second;

  auto lib = std::make_shared<boost::dll::shared_library>();
  try {
    // rtld_now: an unresolved symbol is reported here, not as a crash at first call.
    lib->load(canonical, boost::dll::load_mode::rtld_now | boost::dll::load_mode::rtld_local);
  } catch (const std::exception& e) {
    throw Error("cannot load plugin library " + quoted(file) + ": " + load_failure_reason(e));
  }

  if (!lib->has(VITA_ENTRY_SYMBOL)) {
    throw Error("plugin library " + quoted(file) + " is not a VITA plugin: no entry symbol " VITA_ENTRY_SYMBOL);
  }
  auto& entry = lib->get<vita_entry_fn>(VITA_ENTRY_SYMBOL);

  const PluginDescriptor* d = nullptr;
  try {
    d = entry();
  } catch (const std::exception& e) {
    throw Error("plugin library " + quoted(file) + ": " VITA_ENTRY_SYMBOL " threw: " + e.what());
  } catch (...) {
    throw Error("plugin library " + quoted(file) + ": " VITA_ENTRY_SYMBOL " threw a non-standard exception");
  }
  if (d == nullptr) {
    throw Error("plugin library " + quoted(file) + ": " VITA_ENTRY_SYMBOL " returned null");
  }

  // Only magic and abi_version have a fixed place in every SDK; nothing else in the
  // descriptor may be read until both match.
  if (d->magic != VITA_PLUGIN_MAGIC) {
    throw Error("plugin library " + quoted(file) + " is not a VITA plugin (bad magic " + hex(d->magic) + ", expected " +
                hex(VITA_PLUGIN_MAGIC) + ")");
  }
  if (d->abi_version != VITA_ABI_VERSION) {
    throw Error("plugin library " + quoted(file) + " was built for VITA ABI " + std::to_string(d->abi_version) +
                ", this host speaks " + std::to_string(VITA_ABI_VERSION) +
                "; rebuild it against VITA SDK " VITA_SDK_VERSION);
  }
  const char* build_id = d->build_id ? d->build_id : "(none)";
  if (std::strcmp(build_id, VITA_BUILD_ID) != 0) {
    throw Error("plugin library " + quoted(file) + " was built as '" + build_id +
                "', this host as '" VITA_BUILD_ID
                "' (C++ library, nlohmann_json, spdlog, Eigen); rebuild it with the host's toolchain and libraries");
  }
  if (d->contract == nullptr) {
    throw Error("plugin library " + quoted(file) + " has no contract (descriptor.contract is null)");
  }
  const std::string expected = plugin_name_from_file(file);
  if (!expected.empty() && d->contract->name != expected) {
    throw Error("plugin library " + quoted(file) + " declares contract '" + d->contract->name +
                "' but its file name says '" + expected + "'; a plugin named '" + d->contract->name + "' must be in " +
                plugin_file_name(d->contract->name));
  }
  if (d->create != nullptr && d->destroy == nullptr) {
    throw Error("plugin library " + quoted(file) + " has create but no destroy function");
  }
  if (d->leaf_count > 0 && d->leaves == nullptr) {
    throw Error("plugin library " + quoted(file) + " declares " + std::to_string(d->leaf_count) +
                " leaf types but no leaf table");
  }
  for (std::size_t i = 0; i < d->leaf_count; ++i) {
    if (d->leaves[i].create == nullptr) {
      throw Error("plugin library " + quoted(file) + ": leaf type '" + d->leaves[i].name + "' has no create function");
    }
  }

  auto result = std::make_shared<PluginLibrary>();
  result->path_ = canonical;
  result->data_dir_ = plugin_data_dir(canonical, d->contract->name);
  result->handle_ = std::static_pointer_cast<void>(lib);
  result->descriptor_ = d;
  loaded_.emplace(key, result);
  return result;
}

}  // namespace vita::core
