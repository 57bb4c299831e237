#include "test_helpers.hpp"

#include <vita/core/diagnostics.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/messages.hpp>

#include <catch2/catch.hpp>

#include <algorithm>

#include <dlfcn.h>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using vita::core::PluginRegistry;

namespace {

const fs::path kFixtures = VITA_TEST_PLUGIN_DIR;

fs::path fixture(const std::string& plugin) { return kFixtures / vita::core::plugin_file_name(plugin); }

// Whether the dynamic linker still has `file` mapped. RTLD_NOLOAD never loads; when it
// finds the library it takes a reference, which is given back at once.
bool is_mapped(const fs::path& file) {
  void* h = ::dlopen(file.c_str(), RTLD_NOW | RTLD_NOLOAD);
  if (h == nullptr) return false;
  ::dlclose(h);
  return true;
}

std::string refusal(const std::string& plugin) {
  PluginRegistry registry({kFixtures});
  try {
    registry.load(plugin);
  } catch (const vita::core::Error& e) {
    return e.what();
  }
  FAIL("loading " << plugin << " was not refused");
  return {};
}

// After any refusal the same process must still load and run a good plugin.
void host_still_works() {
  PluginRegistry registry({kFixtures});
  auto lib = registry.load("test.leaves");
  auto node = lib->create_node();
  vita::testing::RecordingContext ctx;
  vita::msg::Record r;
  r.fields["x"] = 1;
  const auto m = r.to_message();
  node->configure(vita::Params(nlohmann::json{{"gain", 2.5}}));
  node->on_message(ctx, vita::Input{"in", m});
  REQUIRE(ctx.published.size() == 1);
  CHECK(vita::msg::Record::from_message(ctx.published[0].second).fields.at("gain") == 2.5);
}

}  // namespace

TEST_CASE("plugin file names map to plugin names and back", "[plugin]") {
  CHECK(vita::core::plugin_name_from_file("vita-policy.dqn.so") == "policy.dqn");
  CHECK(vita::core::plugin_name_from_file("/some/dir/vita-sensor.mic.so") == "sensor.mic");
  CHECK(vita::core::plugin_name_from_file("libvita-policy.dqn.so").empty());
  CHECK(vita::core::plugin_name_from_file("vita-.so").empty());
  CHECK(vita::core::plugin_name_from_file("vita-policy.dqn.so.1").empty());
  CHECK(vita::core::plugin_name_from_file("vita-policy.dqn.dylib").empty());
  CHECK(vita::core::plugin_file_name("policy.dqn") == "vita-policy.dqn.so");
}

TEST_CASE("a good plugin loads with its contract, node and leaf types", "[plugin]") {
  PluginRegistry registry({kFixtures});
  auto lib = registry.load("test.leaves");
  REQUIRE(lib);
  CHECK(lib->path() == fs::canonical(fixture("test.leaves")));
  CHECK(lib->descriptor().abi_version == VITA_ABI_VERSION);
  CHECK(std::string(lib->descriptor().sdk_version) == VITA_SDK_VERSION);

  const vita::Contract& c = lib->contract();
  CHECK(c.name == "test.leaves");
  CHECK(c.kind == vita::Kind::utility);
  REQUIRE(c.find_input("in") != nullptr);
  CHECK(c.find_input("in")->type == "record");
  CHECK_FALSE(c.find_input("in")->required);
  REQUIRE(c.find_output("out") != nullptr);
  REQUIRE(c.find_param("gain") != nullptr);
  CHECK(c.find_param("gain")->default_value == 1.0);
  CHECK(vita::to_json(c)["name"] == "test.leaves");

  host_still_works();

  const auto leaves = lib->leaf_types();
  REQUIRE(leaves.size() == 2);
  CHECK(leaves[0]->name == "CountTicks");
  CHECK(leaves[1]->name == "SetKey");
  REQUIRE(leaves[0]->params.size() == 1);
  CHECK(leaves[0]->params[0].name == "ticks");

  SECTION("CountTicks succeeds on the n-th tick and restarts after halt") {
    auto leaf = leaves[0]->create(vita::Params(nlohmann::json{{"ticks", 3}}));
    vita::test::FakeLeafContext ctx;
    CHECK(leaf->tick(ctx) == vita::Status::running);
    CHECK(leaf->tick(ctx) == vita::Status::running);
    CHECK(leaf->tick(ctx) == vita::Status::success);
    CHECK(ctx.board.get("count_ticks") == 3);
    leaf->halt(ctx);
    CHECK(leaf->tick(ctx) == vita::Status::running);
  }
  SECTION("SetKey writes the blackboard") {
    auto leaf = leaves[1]->create(vita::Params(nlohmann::json{{"key", "mood"}, {"value", {{"score", 4}}}}));
    vita::test::FakeLeafContext ctx;
    CHECK(leaf->tick(ctx) == vita::Status::success);
    CHECK(ctx.board.get("mood") == nlohmann::json({{"score", 4}}));
  }
}

TEST_CASE("a library is loaded once and stays loaded while a node of it lives", "[plugin]") {
  const fs::path file = fs::canonical(fixture("test.leaves"));
  REQUIRE_FALSE(is_mapped(file));  // nothing else in this test program holds it
  std::shared_ptr<vita::Node> node;
  {
    PluginRegistry registry({kFixtures});
    auto a = registry.load("test.leaves");
    auto b = registry.load_file(kFixtures / "." / file.filename());
    CHECK(a.get() == b.get());
    node = a->create_node();
    CHECK(is_mapped(file));
  }
  // Registry and library object are gone; the node's code must still be there.
  CHECK(is_mapped(file));
  vita::testing::RecordingContext ctx;
  vita::msg::Record r;
  const auto m = r.to_message();
  node->on_message(ctx, vita::Input{"in", m});
  CHECK(ctx.published.size() == 1);
  ctx.published.clear();  // messages may hold nothing of the library, but be strict
  node.reset();
  CHECK_FALSE(is_mapped(file));
}

TEST_CASE("a library with another ABI version is refused without crashing", "[plugin]") {
  const std::string what = refusal("test.bad_abi");
  CHECK_THAT(what, Contains(fixture("test.bad_abi").string()));
  CHECK_THAT(what, Contains("built for VITA ABI 999, this host speaks " + std::to_string(VITA_ABI_VERSION)));
  host_still_works();
}

TEST_CASE("a library built with another nlohmann-json version is refused, naming both build ids", "[plugin][abi]") {
  // The fixture's build id is the host's with nlohmann-json's minor version changed
  // (tests/plugins/other_json): the same toolchain, only the library's number differs.
  const std::string host = VITA_BUILD_ID;
  const std::string json_version = "nlohmann_json=" + std::to_string(NLOHMANN_JSON_VERSION_MAJOR) + "." +
                                   std::to_string(NLOHMANN_JSON_VERSION_MINOR) + ".";
  REQUIRE(host.find(json_version) != std::string::npos);
  std::string plugin = host;
  plugin.replace(plugin.find(json_version), json_version.size(),
                 "nlohmann_json=" + std::to_string(NLOHMANN_JSON_VERSION_MAJOR) + "." +
                     std::to_string(NLOHMANN_JSON_VERSION_MINOR == 10 ? 9 : 10) + ".");
  const std::string what = refusal("test.other_json");
  CHECK_THAT(what, Contains(fixture("test.other_json").string()));
  CHECK_THAT(what, Contains("was built as '" + plugin + "', this host as '" + host + "'"));
  host_still_works();
}

TEST_CASE("the build id names the C++ library and the versions of nlohmann-json, spdlog and Eigen", "[plugin][abi]") {
  const std::string id = VITA_BUILD_ID;
  auto version = [](int a, int b, int c) {
    return std::to_string(a) + "." + std::to_string(b) + "." + std::to_string(c);
  };
  CHECK_THAT(id, Contains(" nlohmann_json=" + version(NLOHMANN_JSON_VERSION_MAJOR, NLOHMANN_JSON_VERSION_MINOR,
                                                      NLOHMANN_JSON_VERSION_PATCH)));
  CHECK_THAT(id, Contains(" spdlog=" + version(SPDLOG_VER_MAJOR, SPDLOG_VER_MINOR, SPDLOG_VER_PATCH)));
  CHECK_THAT(id, Contains(" eigen=" + version(EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION)));
}

TEST_CASE("VITA_SDK_VERSION is the project's version from the top CMakeLists.txt", "[plugin][abi]") {
  std::ifstream in(fs::path(VITA_SOURCE_DIR) / "CMakeLists.txt");
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  const std::string key = "project(vita VERSION ";
  const auto at = text.find(key);
  REQUIRE(at != std::string::npos);
  const auto from = at + key.size();
  CHECK(text.substr(from, text.find_first_of(" )", from) - from) == VITA_SDK_VERSION);
}

TEST_CASE("a library with the entry symbol but a foreign descriptor is refused", "[plugin]") {
  const std::string what = refusal("test.not_vita");
  CHECK_THAT(what, Contains(fixture("test.not_vita").string()));
  CHECK_THAT(what, Contains("not a VITA plugin (bad magic 0xdeadbeef"));
  host_still_works();
}

TEST_CASE("a shared library without the entry symbol is refused", "[plugin]") {
  const std::string what = refusal("test.no_entry");
  CHECK_THAT(what, Contains(fixture("test.no_entry").string()));
  CHECK_THAT(what, Contains("is not a VITA plugin: no entry symbol vita_plugin_entry"));
  host_still_works();
}

TEST_CASE("a library whose contract names another plugin is refused", "[plugin]") {
  const std::string what = refusal("test.wrong_name");
  CHECK_THAT(what, Contains(fixture("test.wrong_name").string()));
  CHECK_THAT(what, Contains("declares contract 'test.other'"));
  CHECK_THAT(what, Contains("file name says 'test.wrong_name'"));
  host_still_works();
}

TEST_CASE("a file that is not a shared library is refused with the loader's reason", "[plugin]") {
  vita::test::TempDir dir;
  dir.write("vita-test.garbage.so",
            "This is a text file with a plugin's name. It is long enough for the dynamic loader\n"
            "to read a whole ELF header from it and find that it is not one.\n");
  PluginRegistry registry({dir.path()});
  const auto names = registry.available();  // listing reads names only, so it is there
  CHECK(std::find(names.begin(), names.end(), "test.garbage") != names.end());
  try {
    registry.load("test.garbage");
    FAIL("a text file was accepted as a plugin");
  } catch (const vita::core::Error& e) {
    const std::string what = e.what();
    CHECK_THAT(what, Contains("cannot load plugin library"));
    CHECK_THAT(what, Contains((dir / "vita-test.garbage.so").string()));
    CHECK_THAT(what, Contains("invalid ELF header"));
  }
  host_still_works();
}

TEST_CASE("load_file refuses a path that does not exist", "[plugin]") {
  PluginRegistry registry;
  CHECK_THROWS_WITH(registry.load_file(kFixtures / "vita-test.nowhere.so"),
                    Contains("vita-test.nowhere.so") && Contains("does not exist"));
}

TEST_CASE("an exception from a plugin's constructor becomes an error naming the library", "[plugin]") {
  PluginRegistry registry({kFixtures});
  auto lib = registry.load("test.throws_ctor");  // loading is fine, constructing is not
  CHECK(lib->contract().kind == vita::Kind::sensor);
  try {
    lib->create_node();
    FAIL("create_node did not throw");
  } catch (const vita::core::Error& e) {
    CHECK_THAT(e.what(), Contains(fixture("test.throws_ctor").string()));
    CHECK_THAT(e.what(), Contains("test.throws_ctor"));
    CHECK_THAT(e.what(), Contains("sensor cable unplugged"));
  }
  host_still_works();
}

TEST_CASE("ConfigError thrown by a plugin's configure reaches the host intact", "[plugin]") {
  PluginRegistry registry({kFixtures});
  auto node = registry.load("test.throws_configure")->create_node();
  try {
    node->configure(vita::Params(nlohmann::json{{"low", 5.0}, {"high", 1.0}}));
    FAIL("configure accepted low >= high");
  } catch (const vita::ConfigError& e) {
    CHECK(e.key() == "high");
    CHECK_THAT(e.what(), Contains("greater than 'low'"));
  }
  CHECK_NOTHROW(node->configure(vita::Params(nlohmann::json{{"low", 0.0}, {"high", 1.0}})));
}

TEST_CASE("an unknown plugin names the search paths and what is available", "[plugin]") {
  PluginRegistry registry({kFixtures});
  try {
    registry.load("test.missing");
    FAIL("an unknown plugin was found");
  } catch (const vita::core::Error& e) {
    const std::string what = e.what();
    CHECK_THAT(what, Contains("plugin 'test.missing' not found in " + kFixtures.string()));
    CHECK_THAT(what, Contains("available: "));
    CHECK_THAT(what, Contains("test.bad_abi, "));
    CHECK_THAT(what, Contains("test.leaves"));
  }
  // A name is a file name, never a path out of the search directories.
  CHECK(registry.locate("../test-plugins/test.leaves").empty());
  CHECK_THROWS_AS(registry.load(""), vita::core::Error);
}
