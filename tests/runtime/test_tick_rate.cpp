// The tree runner with a tick rate the loader would refuse (a spec built in code): it used
// to compute a 0 ns period above 1e9 Hz and divide by it (SIGFPE) at the first overrun.
#include "runtime_helpers.hpp"

#include <limits>

using namespace vita_test;
using vita::core::RunOutcome;

TEST_CASE("a tick rate past the format's range still runs the tree instead of crashing", "[runtime][tree]") {
  TempDir dir;
  const auto file = dir.write("p.toml", pipeline_header("fast", "inproc") + R"(
[tree]
root = "main"
[tree.nodes.main]
type = "Sequence"
children = [{ type = "Wait", ms = 20 }, { type = "AlwaysSuccess" }]
)");
  for (double hz : {2e9, 1e300, std::numeric_limits<double>::infinity()}) {
    INFO(hz);
    auto loaded = vita::core::load_pipeline(file);
    REQUIRE(loaded.ok());
    vita::core::PluginRegistry registry(loaded.spec.plugin_paths);
    auto validated = vita::core::validate(loaded.spec, registry);
    REQUIRE(validated.ok());
    loaded.spec.tick_hz = hz;
    vita::core::Runtime runtime(std::move(loaded.spec), std::move(validated));
    runtime.start();
    CHECK(runtime.wait() == RunOutcome::tree_success);
  }
}
