#include "test_helpers.hpp"

#include <vita/core/plugin_registry.hpp>

#include <boost/dll/runtime_symbol_info.hpp>

#include <catch2/catch.hpp>

namespace fs = std::filesystem;
using vita::core::PluginRegistry;

namespace {
const fs::path kFixtures = VITA_TEST_PLUGIN_DIR;

void put_plugin(const vita::test::TempDir& dir, const std::string& name) {
  fs::copy_file(kFixtures / "vita-test.leaves.so", dir / vita::core::plugin_file_name(name));
}
}  // namespace

TEST_CASE("search paths: constructor paths, then VITA_PLUGIN_PATH, then the install dir", "[plugin]") {
  vita::test::TempDir a, b, c;
  const fs::path install = PluginRegistry::install_dir();

  SECTION("without VITA_PLUGIN_PATH") {
    vita::test::ScopedEnv env("VITA_PLUGIN_PATH", std::nullopt);
    PluginRegistry registry({a.path(), b.path()});
    CHECK(registry.search_paths() == std::vector<fs::path>{a.path(), b.path(), install});
  }
  SECTION("VITA_PLUGIN_PATH entries in order, empty entries ignored") {
    vita::test::ScopedEnv env("VITA_PLUGIN_PATH", ":" + c.path().string() + "::" + b.path().string() + ":");
    PluginRegistry registry({a.path()});
    CHECK(registry.search_paths() == std::vector<fs::path>{a.path(), c.path(), b.path(), install});
  }
  SECTION("an empty VITA_PLUGIN_PATH adds nothing") {
    vita::test::ScopedEnv env("VITA_PLUGIN_PATH", "");
    PluginRegistry registry;
    CHECK(registry.search_paths() == std::vector<fs::path>{install});
  }
}

TEST_CASE("the install dir is <exe>/../lib/vita/plugins", "[plugin]") {
  const fs::path exe = boost::dll::program_location();
  CHECK(PluginRegistry::install_dir() == exe.parent_path().parent_path() / "lib" / "vita" / "plugins");
  // Test programs live in <build>/bin like `vita`, so this is where the real plugins are built.
  CHECK(fs::weakly_canonical(PluginRegistry::install_dir()) == fs::weakly_canonical(VITA_PLUGIN_DIR));
}

TEST_CASE("the first search path holding a plugin wins", "[plugin]") {
  vita::test::TempDir a, b;
  put_plugin(b, "test.leaves");
  vita::test::ScopedEnv env("VITA_PLUGIN_PATH", std::nullopt);
  {
    PluginRegistry registry({a.path(), b.path()});
    CHECK(registry.locate("test.leaves") == b / "vita-test.leaves.so");
  }
  put_plugin(a, "test.leaves");
  {
    PluginRegistry registry({a.path(), b.path()});
    CHECK(registry.locate("test.leaves") == a / "vita-test.leaves.so");
    CHECK(registry.load("test.leaves")->path() == fs::canonical(a / "vita-test.leaves.so"));
  }
}

TEST_CASE("VITA_PLUGIN_PATH finds plugins the constructor was not told about", "[plugin]") {
  vita::test::TempDir a, b;
  put_plugin(b, "test.leaves");
  {
    vita::test::ScopedEnv env("VITA_PLUGIN_PATH", std::nullopt);
    CHECK(PluginRegistry({a.path()}).locate("test.leaves").empty());
  }
  vita::test::ScopedEnv env("VITA_PLUGIN_PATH", b.path().string());
  PluginRegistry registry({a.path()});
  CHECK(registry.locate("test.leaves") == b / "vita-test.leaves.so");
  auto lib = registry.load("test.leaves");
  CHECK(lib->contract().name == "test.leaves");
  // Constructor paths still come first.
  put_plugin(a, "test.leaves");
  CHECK(PluginRegistry({a.path()}).locate("test.leaves") == a / "vita-test.leaves.so");
}

TEST_CASE("available() lists plugin file names, sorted and unique, loading nothing", "[plugin]") {
  vita::test::TempDir a, b;
  vita::test::ScopedEnv env("VITA_PLUGIN_PATH", std::nullopt);
  a.write("vita-sensor.mic.so", "not loaded, so content does not matter");
  a.write("vita-policy.dqn.so", "");
  b.write("vita-policy.dqn.so", "");
  b.write("vita-actuator.voice.so", "");
  b.write("libsomething.so", "");
  b.write("vita-.so", "");
  b.write("vita-notes.txt", "");
  fs::create_directories(b / "vita-dir.plugin.so");  // a directory is not a library
  PluginRegistry registry({a.path(), b.path(), a.path() / "missing"});
  const auto names = registry.available();
  // The install dir may hold real plugins; only this test's directories are checked here.
  std::vector<std::string> ours;
  for (const auto& n : names)
    if (n == "actuator.voice" || n == "policy.dqn" || n == "sensor.mic" || n == "dir.plugin") ours.push_back(n);
  CHECK(ours == std::vector<std::string>{"actuator.voice", "policy.dqn", "sensor.mic"});
  CHECK(std::is_sorted(names.begin(), names.end()));
  CHECK(std::adjacent_find(names.begin(), names.end()) == names.end());
  CHECK(registry.locate("policy.dqn") == a / "vita-policy.dqn.so");
}
