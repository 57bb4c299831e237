// Params::data_dir(): the host tells each node and tree leaf where its library's data folder
// is, <prefix>/share/vita/<plugin name>/ of the prefix the library was loaded from.
#include "test_helpers.hpp"

#include <vita/core/pipeline_loader.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/core/validator.hpp>

#include <catch2/catch.hpp>

#include <fstream>

namespace fs = std::filesystem;
using vita::core::PluginRegistry;

namespace {

const fs::path kFixtures = VITA_TEST_PLUGIN_DIR;

// A prefix laid out as `cmake --install` lays one out, holding the fixture plugin test.leaves.
fs::path make_prefix(const vita::test::TempDir& dir) {
  const fs::path plugins = dir / "opt" / "lab" / "lib" / "vita" / "plugins";
  fs::create_directories(plugins);
  fs::copy_file(kFixtures / "vita-test.leaves.so", plugins / "vita-test.leaves.so");
  return dir / "opt" / "lab";
}

}  // namespace

TEST_CASE("a plugin's data dir is share/vita/<name> of the prefix its library was found in", "[plugin]") {
  vita::test::TempDir dir;
  const fs::path prefix = fs::canonical(make_prefix(dir));
  vita::test::ScopedEnv env("VITA_PLUGIN_PATH", (prefix / "lib" / "vita" / "plugins").string());
  PluginRegistry registry;
  const auto lib = registry.load("test.leaves");
  CHECK(lib->data_dir() == prefix / "share" / "vita" / "test.leaves");
  CHECK(vita::core::plugin_data_dir("/usr/lib/vita/plugins/vita-x.y.so", "x.y") == "/usr/share/vita/x.y");
}

TEST_CASE("the build tree mirrors the install layout: plugins find their data in <build>/share/vita", "[plugin]") {
  CHECK(fs::weakly_canonical(PluginRegistry::installed_data_dir()) ==
        fs::weakly_canonical(fs::path(VITA_BINARY_DIR) / "share" / "vita"));
  vita::test::ScopedEnv env("VITA_PLUGIN_PATH", std::nullopt);
  PluginRegistry registry({VITA_PLUGIN_DIR});
  const auto lib = registry.load("language.template");
  CHECK(lib->data_dir() == PluginRegistry::installed_data_dir() / "language.template");
  CHECK(fs::is_regular_file(lib->data_dir() / "afinn-165.json"));
}

TEST_CASE("validate() gives every node and every plugin leaf its library's data dir", "[plugin]") {
  vita::test::TempDir dir;
  const fs::path prefix = fs::canonical(make_prefix(dir));
  std::ofstream(dir / "p.toml") << "[pipeline]\nname = \"d\"\nplugin_paths = [\"opt/lab/lib/vita/plugins\"]\n"
                                   "[[node]]\nid = \"fwd\"\nplugin = \"test.leaves\"\n"
                                   "[tree]\nroot = \"count\"\n[tree.nodes.count]\ntype = \"CountTicks\"\n";
  vita::test::ScopedEnv env("VITA_PLUGIN_PATH", std::nullopt);
  const auto loaded = vita::core::load_pipeline(dir / "p.toml");
  REQUIRE(loaded.ok());
  PluginRegistry registry(loaded.spec.plugin_paths);
  const auto result = vita::core::validate(loaded.spec, registry);
  INFO((result.errors.empty() ? std::string() : result.errors.front().str()));
  REQUIRE(result.ok());
  const fs::path expected = prefix / "share" / "vita" / "test.leaves";
  CHECK(result.nodes.at("fwd").params.data_dir() == expected);
  REQUIRE(result.leaves.count("CountTicks") == 1);
  CHECK(result.leaves.at("CountTicks").data_dir == expected);
}
