// Finding and loading plugin libraries. A plugin named "policy.dqn" lives in a file called
// vita-policy.dqn.so, looked up in order in: the pipeline's plugin_paths, the directories in
// VITA_PLUGIN_PATH (colon-separated), and the install directory (<exe>/../lib/vita/plugins).
// A plugin's data folder is <prefix>/share/vita/<plugin name>/ of the prefix its library was
// loaded from (<prefix>/lib/vita/plugins/); the build tree has the same layout.
#pragma once

#include <vita/abi.hpp>
#include <vita/contract.hpp>
#include <vita/node.hpp>
#include <vita/tree_leaf.hpp>

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace vita::core {

// A loaded, checked plugin library; keeps the library mapped while any node of it lives.
class PluginLibrary {
 public:
  const std::filesystem::path& path() const { return path_; }
  // What the host passes as Params::data_dir() to this library's nodes and leaves.
  const std::filesystem::path& data_dir() const { return data_dir_; }
  const Contract& contract() const { return *descriptor_->contract; }
  const PluginDescriptor& descriptor() const { return *descriptor_; }
  std::vector<const LeafType*> leaf_types() const;

  // Constructs a node; an exception from the plugin's constructor becomes a core::Error
  // naming the library. The node keeps this library loaded.
  std::shared_ptr<Node> create_node() const;

 private:
  friend class PluginRegistry;
  std::filesystem::path path_;
  std::filesystem::path data_dir_;
  std::shared_ptr<void> handle_;  // the library (Boost.DLL), unloaded with the last user
  const PluginDescriptor* descriptor_ = nullptr;
};

class PluginRegistry {
 public:
  // `extra_paths` come first (the pipeline's plugin_paths).
  explicit PluginRegistry(std::vector<std::filesystem::path> extra_paths = {});

  const std::vector<std::filesystem::path>& search_paths() const { return paths_; }

  // Plugin names found on the search paths, from file names (nothing is loaded).
  std::vector<std::string> available() const;
  std::filesystem::path locate(const std::string& plugin) const;  // empty if not found

  // Loads (once) and checks the library for `plugin`; throws core::Error naming the file and
  // the reason: not found (listing what was), not loadable, no entry symbol, not a VITA
  // plugin, another ABI version or C++ library, contract name differing from the file name.
  std::shared_ptr<const PluginLibrary> load(const std::string& plugin);
  // Same checks for one library file given by path.
  std::shared_ptr<const PluginLibrary> load_file(const std::filesystem::path& file);

  static std::filesystem::path install_dir();         // <exe>/../lib/vita/plugins
  static std::filesystem::path installed_data_dir();  // <exe>/../share/vita

 private:
  std::vector<std::filesystem::path> paths_;
  std::map<std::string, std::shared_ptr<const PluginLibrary>> loaded_;
};

// "vita-policy.dqn.so" -> "policy.dqn"; empty when the name is not a plugin file name.
std::string plugin_name_from_file(const std::filesystem::path& file);
std::string plugin_file_name(const std::string& plugin);
// The folders of a colon-separated environment variable (VITA_PLUGIN_PATH), empty entries
// left out; none when it is unset.
std::vector<std::filesystem::path> paths_from_env(const char* variable);
// The data folder of `plugin` loaded from `library` (.../lib/vita/plugins/vita-x.so ->
// .../share/vita/x), whether or not it exists.
std::filesystem::path plugin_data_dir(const std::filesystem::path& library, const std::string& plugin);

}  // namespace vita::core
