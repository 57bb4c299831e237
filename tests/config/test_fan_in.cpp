// Several producers wired into one input port.
#include "config_helpers.hpp"

#include <vita/core/pipeline_loader.hpp>
#include <vita/core/validator.hpp>

#include <catch2/catch.hpp>

namespace {
const std::string kHeader = std::string("[pipeline]\nplugin_paths = [\"") + VITA_TEST_PLUGIN_DIR + "\"]\n";
}  // namespace

TEST_CASE("an array of sources fans several producers into one input", "[config][wiring]") {
  vita::test::TempDir dir;
  const auto file = dir.write("ok.toml", kHeader + R"(
[[node]]
id = "a"
plugin = "test.counter"
[[node]]
id = "b"
plugin = "test.counter"
[[node]]
id = "sink"
plugin = "test.sink"
inputs = { in = ["a/out", { from = "b/out", queue = 3, policy = "block" }] }
)");
  auto loaded = vita::core::load_pipeline(file);
  REQUIRE(loaded.ok());
  const auto* sink = loaded.spec.find_node("sink");
  REQUIRE(sink);
  REQUIRE(sink->inputs.size() == 2);
  CHECK(sink->inputs[0].port == "in");
  CHECK(sink->inputs[0].from_node == "a");
  CHECK(sink->inputs[1].from_node == "b");
  CHECK(sink->inputs[1].queue_size == 3);
  CHECK(sink->inputs[1].policy == vita::core::QueuePolicy::block);
  vita::core::PluginRegistry registry(loaded.spec.plugin_paths);
  CHECK(vita::core::validate(loaded.spec, registry).ok());
}

TEST_CASE("the same producer wired twice into one input is an error", "[config][wiring]") {
  vita::test::TempDir dir;
  const auto file = dir.write("twice.toml", kHeader + R"(
[[node]]
id = "a"
plugin = "test.counter"
[[node]]
id = "sink"
plugin = "test.sink"
inputs = { in = ["a/out", "a/out"] }
)");
  auto loaded = vita::core::load_pipeline(file);
  REQUIRE(loaded.ok());
  vita::core::PluginRegistry registry(loaded.spec.plugin_paths);
  const auto result = vita::core::validate(loaded.spec, registry);
  REQUIRE(result.errors.size() == 1);
  CHECK_DIAG(result.errors, "node[sink].inputs.in", "twice.toml", 10, "'a/out' is wired to input 'in' twice");
}

TEST_CASE("an empty source array is an error", "[config][wiring]") {
  vita::test::TempDir dir;
  const auto file = dir.write("empty.toml", kHeader + R"(
[[node]]
id = "sink"
plugin = "test.sink"
inputs = { in = [] }
)");
  auto loaded = vita::core::load_pipeline(file);
  REQUIRE(loaded.errors.size() == 1);
  CHECK_DIAG(loaded.errors, "node[sink].inputs.in", "empty.toml", 7, "at least one");
}
