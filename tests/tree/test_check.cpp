#include "tree_support.hpp"

using namespace vita;
using namespace vita::test;
using core::bt::check_tree;
using core::bt::TreeRequirements;

namespace {

// The one diagnostic with `key`; fails the test when there is none or several.
core::Diagnostic only(const core::Diagnostics& ds, const std::string& key) {
  std::vector<core::Diagnostic> hits;
  for (const auto& d : ds)
    if (d.key == key) hits.push_back(d);
  INFO("diagnostics:");
  for (const auto& d : ds) INFO(d.str());
  REQUIRE(hits.size() == 1);
  return hits.front();
}

std::string all(const core::Diagnostics& ds) {
  std::string s;
  for (const auto& d : ds) s += d.str() + "\n";
  return s;
}

}  // namespace

TEST_CASE("check_tree accepts a well-formed tree and no tree at all") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"greet", "main[1]"})
      .node("greet", "Publish", {{"topic", "say"}, {"body", {{"text", "hi {name}"}}}})
      .node("main[1]", "Wait", {{"ms", 100}});
  CHECK(all(check_tree(b.spec, {}, nullptr)).empty());
  CHECK(check_tree(core::TreeSpec{}, {}, nullptr).empty());
}

TEST_CASE("check_tree: unknown type lists the known ones, plugin leaves included") {
  LeafType count{"CountWords", "", {}, nullptr};
  core::bt::LeafRegistry leaves{{"CountWords", &count}};
  SpecBuilder b;
  b.node("main", "Sequense", {}, {"a"}).node("a", "AlwaysSuccess");
  auto d = only(check_tree(b.spec, leaves, nullptr), "tree.nodes.main.type");
  CHECK_THAT(d.message, Catch::Contains("unknown node type 'Sequense'"));
  CHECK_THAT(d.message, Catch::Contains("Sequence, Fallback, Parallel"));
  CHECK_THAT(d.message, Catch::Contains("plugin leaves: CountWords"));
  CHECK(d.loc.line == 2);
}

TEST_CASE("check_tree: arguments are checked against the type's parameter specs") {
  SECTION("unknown argument, with its location") {
    SpecBuilder b;
    b.node("main", "Wait", {{"ms", 1}, {"seconds", 2}});
    auto d = only(check_tree(b.spec, {}, nullptr), "tree.nodes.main.seconds");
    CHECK_THAT(d.message, Catch::Contains("unknown argument 'seconds' for Wait (it takes: ms)"));
    CHECK(d.loc.file == "tree.toml");
    CHECK(d.loc.column == 11);  // the second argument's column in SpecBuilder
  }
  SECTION("argument of a type that takes none") {
    SpecBuilder b;
    b.node("main", "AlwaysSuccess", {{"x", 1}});
    CHECK_THAT(only(check_tree(b.spec, {}, nullptr), "tree.nodes.main.x").message, Catch::Contains("takes none"));
  }
  SECTION("missing required argument") {
    SpecBuilder b;
    b.node("main", "Publish", {{"body", json::object()}});
    CHECK_THAT(only(check_tree(b.spec, {}, nullptr), "tree.nodes.main.topic").message,
               Catch::Contains("missing required argument 'topic'"));
  }
  SECTION("wrong type, worded by check_param") {
    SpecBuilder b;
    b.node("main", "Wait", {{"ms", "fast"}});
    CHECK_THAT(only(check_tree(b.spec, {}, nullptr), "tree.nodes.main.ms").message,
               Catch::Contains("expected integer"));
  }
  SECTION("range and choices") {
    SpecBuilder b;
    b.node("main", "Sequence", {}, {"r", "c"})
        .node("r", "Repeat", {{"count", 0}}, {"x"})
        .node("x", "AlwaysSuccess")
        .node("c", "Condition", {{"key", "k"}, {"op", "~="}, {"value", 1}});
    auto ds = check_tree(b.spec, {}, nullptr);
    CHECK_THAT(only(ds, "tree.nodes.r.count").message, Catch::Contains("expected integer"));
    CHECK_THAT(only(ds, "tree.nodes.c.op").message, Catch::Contains("expected one of \"==\""));
  }
  SECTION("rules across arguments") {
    SpecBuilder b;
    b.node("main", "Sequence", {}, {"c", "s", "p", "w", "k"})
        .node("c", "Condition", {{"key", "k"}, {"op", "<"}})
        .node("s", "SetBlackboard", {{"key", "k"}})
        .node("p", "Publish", {{"topic", "a/b"}, {"message", "audoi"}})
        .node("w", "WaitMessage", {{"topic", "mic"}})
        .node("k", "CallService", {{"service", "policy/decide/x"}});
    auto ds = check_tree(b.spec, {}, nullptr);
    CHECK_THAT(only(ds, "tree.nodes.c.value").message, Catch::Contains("op '<' compares with `value`"));
    CHECK_THAT(only(ds, "tree.nodes.s.value").message, Catch::Contains("op 'set' needs a `value`"));
    CHECK_THAT(only(ds, "tree.nodes.p.topic").message, Catch::Contains("without '/'"));
    b.spec.nodes["p"].args["topic"] = "status";
    CHECK_THAT(only(check_tree(b.spec, {}, nullptr), "tree.nodes.p.topic").message,
               Catch::Contains("reserved for the tree's status events"));
    CHECK_THAT(only(ds, "tree.nodes.p.message").message, Catch::Contains("unknown message type 'audoi'"));
    CHECK_THAT(only(ds, "tree.nodes.w.topic").message, Catch::Contains("expected \"node_id/port\""));
    // WaitMessage's timeout: milliseconds in range, or one whole "{key}".
    for (const json& bad : {json("soon"), json("{a}{b}"), json("wait {a}"), json(-1), json(86'400'001), json(1.5)}) {
      SpecBuilder w;
      w.node("main", "WaitMessage", {{"topic", "a/b"}, {"timeout_ms", bad}});
      INFO(bad.dump());
      CHECK_THAT(only(check_tree(w.spec, {}, nullptr), "tree.nodes.main.timeout_ms").message,
                 Catch::Contains("timeout_ms") || Catch::Contains("expected"));
    }
    for (const json& good : {json("{answer_timeout_ms}"), json(0), json(86'400'000)}) {
      SpecBuilder w;
      w.node("main", "WaitMessage", {{"topic", "a/b"}, {"timeout_ms", good}});
      CHECK(check_tree(w.spec, {}, nullptr).empty());
    }
    // A "{key}" the starting blackboard holds is checked as its value there; one it does not
    // hold (set by the tree later) is left to the wait.
    {
      SpecBuilder w;
      w.node("main", "WaitMessage", {{"topic", "a/b"}, {"timeout_ms", "{answer_timeout_ms}"}});
      const json soon = {{"answer_timeout_ms", "soon"}};
      CHECK_THAT(only(check_tree(w.spec, {}, nullptr, &soon), "tree.nodes.main.timeout_ms").message,
                 Catch::Contains("\"{answer_timeout_ms}\" is \"soon\" on the blackboard"));
      const json negative = {{"answer_timeout_ms", -5}};
      CHECK_THAT(only(check_tree(w.spec, {}, nullptr, &negative), "tree.nodes.main.timeout_ms").message,
                 Catch::Contains("is -5 on the blackboard"));
      const json fine = {{"answer_timeout_ms", 90000}}, other = {{"another_key", "soon"}};
      CHECK(check_tree(w.spec, {}, nullptr, &fine).empty());
      CHECK(check_tree(w.spec, {}, nullptr, &other).empty());
    }
    CHECK_THAT(only(ds, "tree.nodes.k.service").message, Catch::Contains("expected \"node_id/service\""));
  }
  SECTION("plugin leaf parameters") {
    LeafType t{"Blink", "", {}, nullptr};
    t.params.push_back(ParamSpec{"times", ParamType::integer, nullptr, 1.0, 10.0, {}, ""});
    core::bt::LeafRegistry leaves{{"Blink", &t}};
    SpecBuilder b;
    b.node("main", "Sequence", {}, {"a", "b"}).node("a", "Blink").node("b", "Blink", {{"times", 11}});
    auto ds = check_tree(b.spec, leaves, nullptr);
    CHECK_THAT(only(ds, "tree.nodes.a.times").message, Catch::Contains("missing required argument 'times'"));
    CHECK_THAT(only(ds, "tree.nodes.b.times").message, Catch::Contains("expected integer in [1, 10]"));
  }
}

TEST_CASE("check_tree: children, arity, cycles and the root") {
  SECTION("undefined child") {
    SpecBuilder b;
    b.node("main", "Sequence", {}, {"ghost"});
    auto d = only(check_tree(b.spec, {}, nullptr), "tree.nodes.main.children");
    CHECK_THAT(d.message, Catch::Contains("child 'ghost' is not defined"));
    CHECK(d.loc.column == 99);
  }
  SECTION("arity") {
    SpecBuilder b;
    b.node("main", "Sequence", {}, {"inv", "leaf", "empty"})
        .node("inv", "Inverter", {}, {"a", "b"})
        .node("leaf", "AlwaysSuccess", {}, {"a"})
        .node("empty", "Fallback")
        .node("a", "AlwaysSuccess")
        .node("b", "AlwaysFailure");
    auto ds = check_tree(b.spec, {}, nullptr);
    CHECK_THAT(only(ds, "tree.nodes.inv.children").message, Catch::Contains("Inverter takes exactly one child, got 2"));
    CHECK_THAT(only(ds, "tree.nodes.leaf.children").message, Catch::Contains("is a leaf and takes no children"));
    CHECK_THAT(only(ds, "tree.nodes.empty.children").message, Catch::Contains("Fallback needs at least one child"));
  }
  SECTION("decorator without a child") {
    SpecBuilder b;
    b.node("main", "ForceSuccess");
    CHECK_THAT(only(check_tree(b.spec, {}, nullptr), "tree.nodes.main.children").message, Catch::Contains("got 0"));
  }
  SECTION("cycle") {
    SpecBuilder b;
    b.node("main", "Sequence", {}, {"loop"})
        .node("loop", "Fallback", {}, {"inner"})
        .node("inner", "Inverter", {}, {"loop"});
    auto ds = check_tree(b.spec, {}, nullptr);
    REQUIRE(ds.size() == 1);
    CHECK_THAT(ds[0].message, Catch::Contains("cycle in the tree: loop -> inner -> loop"));
    MemoryIO io;
    CHECK_THROWS_AS(Tree::build(b.spec, {}, io, nullptr), core::Error);
  }
  SECTION("self cycle") {
    SpecBuilder b;
    b.node("main", "Inverter", {}, {"main"});
    CHECK_THAT(all(check_tree(b.spec, {}, nullptr)), Catch::Contains("cycle in the tree: main -> main"));
  }
  SECTION("root missing or undefined") {
    SpecBuilder b("");
    b.node("a", "AlwaysSuccess");
    CHECK_THAT(only(check_tree(b.spec, {}, nullptr), "tree.root").message, Catch::Contains("has no `root`"));
    b.spec.root = "nope";
    CHECK_THAT(only(check_tree(b.spec, {}, nullptr), "tree.root").message,
               Catch::Contains("root 'nope' is not defined"));
  }
  SECTION("Parallel thresholds larger than the child count") {
    SpecBuilder b;
    b.node("main", "Parallel", {{"success_threshold", 3}, {"failure_threshold", 4}}, {"a", "b"})
        .node("a", "AlwaysSuccess")
        .node("b", "AlwaysSuccess");
    auto ds = check_tree(b.spec, {}, nullptr);
    CHECK_THAT(only(ds, "tree.nodes.main.success_threshold").message,
               Catch::Contains("success_threshold 3 is larger than the number of children (2)"));
    CHECK_THAT(only(ds, "tree.nodes.main.failure_threshold").message, Catch::Contains("failure_threshold 4"));
  }
}

TEST_CASE("check_tree fills the tree's requirements from reachable nodes") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"say", "say2", "hear", "ask", "ask2", "hear2"})
      .node("say", "Publish", {{"topic", "say"}, {"message", "utterance"}})
      .node("say2", "Publish", {{"topic", "say"}, {"message", "utterance"}})
      .node("hear", "WaitMessage", {{"topic", "asr/text"}})
      .node("hear2", "WaitMessage", {{"topic", "asr/text"}, {"timeout_ms", 5}})
      .node("ask", "CallService", {{"service", "policy/decide"}, {"message", "features"}})
      .node("ask2", "CallService", {{"service", "policy/decide"}, {"message", "features"}})
      .node("unused", "Publish", {{"topic", "never"}});
  TreeRequirements req;
  REQUIRE(all(check_tree(b.spec, {}, &req)).empty());
  CHECK(req.outputs == std::map<std::string, std::string>{{"say", "utterance"}});
  CHECK(req.output_locs.at("say").line == 3);
  REQUIRE(req.subscriptions.size() == 1);
  CHECK(req.subscriptions.begin()->first == "asr/text");
  REQUIRE(req.services.size() == 1);
  CHECK(req.services[0].service == "policy/decide");
  CHECK(req.services[0].request_type == "features");

  SECTION("one topic with two types is an error") {
    b.spec.nodes["say2"].args["message"] = "text";
    auto d = only(check_tree(b.spec, {}, nullptr), "tree.nodes.say2.message");
    CHECK_THAT(d.message, Catch::Contains("published as 'text' here and as 'utterance' at tree.toml:3"));
  }
}

TEST_CASE("Tree::build refuses a tree with errors, listing them") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"x"}).node("x", "Wait");
  MemoryIO io;
  try {
    Tree::build(b.spec, {}, io, nullptr);
    FAIL("build accepted a bad tree");
  } catch (const core::Error& e) {
    CHECK_THAT(e.what(), Catch::Contains("tree.nodes.x.ms: missing required argument 'ms'"));
  }
}
