// How deep and how big a tree may be once built: every node type ticks its children
// recursively and a named node used twice is built twice, so both are bounded at checking,
// with an error at a node of the tree, before anything recurses or allocates.
#include "tree_support.hpp"

#include <vita/core/pipeline_loader.hpp>

#include <vita_test/temp_dir.hpp>

using namespace vita;
using namespace vita::test;
using core::bt::check_tree;

namespace {

std::string n(int i) { return "n" + std::to_string(i); }

// n0 -> n1 -> ... -> n<depth-1>, each an Inverter over the next, ending in a leaf.
SpecBuilder chain(int depth) {
  SpecBuilder b("n0");
  for (int i = 0; i + 1 < depth; ++i) b.node(n(i), "Inverter", json::object(), {n(i + 1)});
  b.node(n(depth - 1), "AlwaysSuccess");
  return b;
}

const core::Diagnostic* with_text(const core::Diagnostics& ds, const std::string& text) {
  for (const auto& d : ds)
    if (d.message.find(text) != std::string::npos) return &d;
  return nullptr;
}

std::string all(const core::Diagnostics& ds) {
  std::string s;
  for (const auto& d : ds) s += d.str() + "\n";
  return s;
}

}  // namespace

TEST_CASE("a tree 100 levels deep is built and ticked, 101 levels are refused at the node past the limit",
          "[tree][limits]") {
  auto ok = chain(100);
  INFO(all(check_tree(ok.spec, {}, nullptr)));
  REQUIRE(check_tree(ok.spec, {}, nullptr).empty());
  Harness h(ok.spec);
  CHECK(h.tick() == Status::failure);  // 99 inverters over a success

  auto deep = chain(101);
  const auto ds = check_tree(deep.spec, {}, nullptr);
  INFO(all(ds));
  const auto* d = with_text(ds, "more than 100 levels deep");
  REQUIRE(d != nullptr);
  CHECK(d->key == "tree.nodes.n100");
  CHECK(d->loc.line == deep.spec.nodes.at("n100").loc.line);
  CHECK_THROWS_WITH(Harness(deep.spec), Catch::Contains("more than 100 levels deep"));
}

TEST_CASE("a chain of 50,000 named nodes is refused without recursing through it", "[tree][limits]") {
  auto deep = chain(50000);
  const auto ds = check_tree(deep.spec, {}, nullptr);
  CHECK(with_text(ds, "more than 100 levels deep") != nullptr);
  // A cycle through the whole chain is found the same way.
  deep.spec.nodes.at(n(49999)).type = "Inverter";
  deep.spec.nodes.at(n(49999)).children = {n(0)};
  const auto cyc = check_tree(deep.spec, {}, nullptr);
  CHECK(with_text(cyc, "cycle in the tree: n0 -> n1 -> ") != nullptr);
}

TEST_CASE("a named node shared by both children of every level is refused before it is built 2^40 times",
          "[tree][limits]") {
  SpecBuilder b("n0");
  for (int i = 0; i < 40; ++i) b.node(n(i), "Sequence", json::object(), {n(i + 1), n(i + 1)});
  b.node(n(40), "AlwaysSuccess");
  const auto ds = check_tree(b.spec, {}, nullptr);
  INFO(all(ds));
  const auto* d = with_text(ds, "more than 10000 nodes");
  REQUIRE(d != nullptr);
  CHECK(d->key == "tree.root");
  CHECK_THROWS_WITH(Harness(b.spec), Catch::Contains("more than 10000 nodes"));
}

TEST_CASE("a deep tree written in TOML is refused by the loader's nesting limit or the tree's depth limit",
          "[tree][limits]") {
  TempDir tmp;
  // Inline children: each level is a `child` table inside the last, written as headers.
  std::string header = "tree.nodes.r";
  std::string text = "[tree]\nroot = \"r\"\n";
  for (int i = 0; i < 300; ++i) {
    text += "[" + header + "]\ntype = \"Inverter\"\n";
    header += ".child";
  }
  text += "[" + header + "]\ntype = \"AlwaysSuccess\"\n";
  auto inl = core::load_pipeline(tmp.write("inline.toml", text));
  INFO(all(inl.errors));
  CHECK(with_text(inl.errors, "nested more than 100 deep") != nullptr);

  // Named children: shallow TOML, deep tree.
  std::string named = "[tree]\nroot = \"n0\"\n";
  for (int i = 0; i < 150; ++i)
    named += "[tree.nodes." + n(i) + "]\ntype = \"Inverter\"\nchild = \"" + n(i + 1) + "\"\n";
  named += "[tree.nodes." + n(150) + "]\ntype = \"AlwaysSuccess\"\n";
  auto loaded = core::load_pipeline(tmp.write("named.toml", named));
  INFO(all(loaded.errors));
  REQUIRE(loaded.ok());
  const auto ds = check_tree(loaded.spec.tree, {}, nullptr);
  const auto* d = with_text(ds, "more than 100 levels deep");
  REQUIRE(d != nullptr);
  CHECK(d->loc.file.find("named.toml") != std::string::npos);
  CHECK(d->loc.line == 3 + 3 * 100);  // [tree.nodes.n100]
}

TEST_CASE("durations of tree nodes are at most a day", "[tree][limits]") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"w", "t", "c", "m"})
      .node("w", "Wait", {{"ms", 9000000000000000000LL}})
      .node("t", "Timeout", {{"ms", 86400001}}, {"leaf"})
      .node("leaf", "AlwaysSuccess")
      .node("c", "CallService", {{"service", "a/b"}, {"deadline_ms", 86400001}})
      .node("m", "WaitMessage", {{"topic", "a/b"}, {"timeout_ms", 86400001}});
  const auto ds = check_tree(b.spec, {}, nullptr);
  INFO(all(ds));
  for (const char* key :
       {"tree.nodes.w.ms", "tree.nodes.t.ms", "tree.nodes.c.deadline_ms", "tree.nodes.m.timeout_ms"}) {
    INFO(key);
    bool found = false;
    for (const auto& d : ds)
      if (d.key == key && d.message.find("in [") != std::string::npos &&
          d.message.find(", 86400000]") != std::string::npos)
        found = true;
    CHECK(found);
  }
  SpecBuilder ok;
  ok.node("main", "Sequence", {}, {"w", "m"})
      .node("w", "Wait", {{"ms", 86400000}})
      .node("m", "WaitMessage", {{"topic", "a/b"}, {"timeout_ms", 0}});
  CHECK(all(check_tree(ok.spec, {}, nullptr)).empty());
}
