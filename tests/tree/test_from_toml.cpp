// The tree as the pipeline loader hands it over: written in TOML, read by load_pipeline.
#include "tree_support.hpp"

#include <vita/core/pipeline_loader.hpp>

#include <unistd.h>
#include <filesystem>
#include <fstream>

using namespace vita;
using namespace vita::test;

namespace {

core::PipelineSpec load(const std::string& text) {
  static int counter = 0;
  const auto file = std::filesystem::temp_directory_path() /
                    ("vita-tree-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + ".toml");
  std::ofstream(file) << text;
  core::LoadResult r = core::load_pipeline(file);
  std::filesystem::remove(file);
  std::string errors;
  for (const auto& e : r.errors) errors += e.str() + "\n";
  INFO(errors);
  REQUIRE(r.ok());
  return r.spec;
}

}  // namespace

TEST_CASE("the documented example tree loads, checks and runs") {
  const core::PipelineSpec p = load(R"(
[pipeline]
name = "tree-doc"

[blackboard]
name = "Ada"

[tree]
root = "main"

[tree.nodes.main]
type = "Sequence"
children = ["greet", "listen", { type = "Log", text = "heard: {heard}" }]

[tree.nodes.greet]
type = "Publish"
topic = "say"
message = "utterance"
body = { text = "Hello {name}!" }

[tree.nodes.listen]
type = "WaitMessage"
topic = "asr/text"
timeout_ms = 10000
store = "heard"
)");
  core::bt::TreeRequirements req;
  const auto ds = core::bt::check_tree(p.tree, {}, &req);
  CHECK(ds.empty());
  CHECK(req.outputs.at("say") == "utterance");
  CHECK(req.subscriptions.count("asr/text") == 1);
  CHECK(req.output_locs.at("say").line == 17);  // the `topic = "say"` line

  Harness h(p.tree, {}, p.blackboard);
  CHECK(h.tick() == Status::running);
  REQUIRE(h.io.published.size() == 1);
  CHECK(h.io.published[0].message.body == json{{"text", "Hello Ada!"}});
  h.io.feed("asr/text", {{"text", "fine"}}, "text");
  CHECK(h.tick() == Status::success);
  CHECK(h.changed("main[2]", Status::idle, Status::success));  // the inline Log child
  CHECK_THAT(h.log_lines().at(0), Catch::Contains("heard: {\"body\":{\"text\":\"fine\"}"));
}

TEST_CASE("a decorator's `child` and argument locations come through the loader") {
  const core::PipelineSpec p = load(R"(
[tree]
root = "main"

[tree.nodes.main]
type = "Retry"
count = 2
child = { type = "Wait", ms = "soon" }
)");
  const auto ds = core::bt::check_tree(p.tree, {}, nullptr);
  REQUIRE(ds.size() == 1);
  CHECK(ds[0].key == "tree.nodes.main[0].ms");
  CHECK(ds[0].loc.line == 8);
  CHECK_THAT(ds[0].message, Catch::Contains("expected integer"));
}
