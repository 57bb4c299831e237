#include "config_helpers.hpp"

#include <vita/core/pipeline_loader.hpp>
#include <vita/core/validator.hpp>

#include <catch2/catch.hpp>

using vita::core::LoadResult;
using vita::core::PluginRegistry;
using vita::core::ValidationResult;
using vita::test::TempDir;
namespace fs = std::filesystem;

namespace {

struct Checked {
  LoadResult loaded;
  ValidationResult validated;
};

// Loads `text` as `name` and validates it against the test fixture plugins; the file itself
// must load cleanly so that every error seen is the validator's.
Checked check(const TempDir& tmp, const std::string& name, const std::string& text) {
  Checked c;
  c.loaded = vita::core::load_pipeline(tmp.write(name, text));
  INFO(vita::test::dump(c.loaded.errors));
  REQUIRE(c.loaded.ok());
  PluginRegistry reg({VITA_TEST_PLUGIN_DIR});
  c.validated = vita::core::validate(c.loaded.spec, reg);
  return c;
}

}  // namespace

TEST_CASE("a correct pipeline validates and every parameter is resolved", "[config][validator]") {
  TempDir tmp;
  auto c = check(tmp, "sub/good.toml", R"([[node]]
id = "counter"
plugin = "test.counter"

[[node]]
id = "typed"
plugin = "test.typed"
params = { threshold = 0.25, model = "../models/m.bin", rate = 8000 }
inputs = { text = "counter/out" }

[[node]]
id = "sink"
plugin = "test.sink"
inputs = { in = "typed/events" }
)");
  // counter/out is a record and typed/text wants text: the only expected error.
  REQUIRE(c.validated.errors.size() == 1);
  CHECK_DIAG(c.validated.errors, "node[typed].inputs.text", "good.toml", 9,
             "type mismatch: 'counter/out' produces 'record' but input 'text' of 'typed' takes 'text'");

  REQUIRE(c.validated.nodes.count("typed") == 1);
  const auto& typed = c.validated.nodes.at("typed");
  REQUIRE(typed.library);
  CHECK(typed.library->contract().name == "test.typed");
  REQUIRE(typed.spec);
  CHECK(typed.spec->id == "typed");
  const auto& p = typed.params.raw();
  // Every declared parameter is present: the written ones and the defaults.
  CHECK(p.size() == 8);
  CHECK(p["threshold"] == 0.25);
  CHECK(p["rate"] == 8000);
  CHECK(p["mode"] == "fast");
  CHECK(p["labels"] == nlohmann::json::array({"calm"}));
  CHECK(p["verbose"] == false);
  CHECK(p["extra"] == nlohmann::json::object());
  const fs::path dir = fs::weakly_canonical(tmp.path() / "sub");
  CHECK(fs::path(p["model"].get<std::string>()) == (dir / "../models/m.bin").lexically_normal());
  CHECK(fs::path(p["model"].get<std::string>()).is_absolute());
  // Defaults of the other nodes are filled too.
  CHECK(c.validated.nodes.at("counter").params.get<double>("rate_hz") == 100.0);
  CHECK(c.validated.nodes.count("sink") == 1);
}

TEST_CASE("a relative default path is made absolute against the node's file", "[config][validator]") {
  TempDir tmp;
  auto c = check(tmp, "d/p.toml", R"([[node]]
id = "t"
plugin = "test.typed"
params = { threshold = 1 }
inputs = { text = "tree/say" }
[[node]]
id = "u"
plugin = "test.typed"
params = { threshold = 0, model = "" }
inputs = { text = "tree/say" }
[tree]
root = "say"
[tree.nodes.say]
type = "Publish"
topic = "say"
message = "text"
)");
  INFO(vita::test::dump(c.validated.errors));
  REQUIRE(c.validated.ok());
  const auto model = c.validated.nodes.at("t").params.get<std::string>("model");
  CHECK(fs::path(model) == fs::weakly_canonical(tmp.path() / "d") / "models/default.bin");
  // An empty path means "not set" and is not turned into the directory.
  CHECK(c.validated.nodes.at("u").params.get<std::string>("model").empty());
}

TEST_CASE("an unknown plugin lists the available ones", "[config][validator]") {
  TempDir tmp;
  auto c = check(tmp, "unknown.toml", R"([[node]]
id = "a"
plugin = "test.nothing"
)");
  REQUIRE(c.validated.errors.size() == 1);
  CHECK_DIAG(c.validated.errors, "node[a].plugin", "unknown.toml", 3, "unknown plugin 'test.nothing'; available: ");
  CHECK(c.validated.errors[0].message.find("test.typed") != std::string::npos);
  CHECK(c.validated.errors[0].message.find("test.counter") != std::string::npos);
  CHECK(c.validated.nodes.empty());
}

TEST_CASE("a refused plugin library is reported at plugin =", "[config][validator]") {
  TempDir tmp;
  auto c = check(tmp, "refused.toml", R"([[node]]
id = "w"

plugin = "test.wrong_name"
)");
  REQUIRE(c.validated.errors.size() == 1);
  CHECK_DIAG(c.validated.errors, "node[w].plugin", "refused.toml", 4, "wrong_name");
  CHECK(c.validated.nodes.empty());
}

TEST_CASE("parameters: unknown, mistyped, out of range, not a choice, missing", "[config][validator]") {
  TempDir tmp;
  auto c = check(tmp, "params.toml", R"([[node]]
id = "t"
plugin = "test.typed"
inputs = { text = "tree/status" }
[node.params]
rate = "fast"
mode = "slow"
labels = ["a", 3]
weights = [0.5, "x"]
verbose = "yes"
extra = 5
treshold = 0.5
)");
  const auto& e = c.validated.errors;
  INFO(vita::test::dump(e));
  CHECK_DIAG(e, "node[t].params.rate", "params.toml", 6, R"(expected integer in [1, 48000], got "fast")");
  CHECK_DIAG(e, "node[t].params.mode", "params.toml", 7, R"(expected one of "fast", "exact", got "slow")");
  CHECK_DIAG(e, "node[t].params.labels", "params.toml", 8, "expected list of strings, got element 3");
  CHECK_DIAG(e, "node[t].params.weights", "params.toml", 9, "expected list of numbers");
  CHECK_DIAG(e, "node[t].params.verbose", "params.toml", 10, R"(expected boolean, got "yes")");
  CHECK_DIAG(e, "node[t].params.extra", "params.toml", 11, "expected table, got 5");
  CHECK_DIAG(e, "node[t].params.treshold", "params.toml", 12,
             "unknown parameter 'treshold' for plugin 'test.typed'; declared: threshold, mode, model, rate, labels");
  CHECK_DIAG(e, "node[t].params.threshold", "params.toml", 1,
             "missing required parameter 'threshold' (number in [0, 1]: minimum probability)");
  // tree/status is wired but there is no tree: one more, and nothing else.
  CHECK(e.size() == 9);
  CHECK(c.validated.nodes.empty());
}

TEST_CASE("a number out of range names the range", "[config][validator]") {
  TempDir tmp;
  auto c = check(tmp, "range.toml", R"([[node]]
id = "t"
plugin = "test.typed"
params = { threshold = 1.5, rate = 0 }
inputs = { text = "tree/status" }
[tree]
root = "ok"
[tree.nodes.ok]
type = "AlwaysSuccess"
)");
  const auto& e = c.validated.errors;
  INFO(vita::test::dump(e));
  CHECK_DIAG(e, "node[t].params.threshold", "range.toml", 4, "expected number in [0, 1], got 1.5");
  CHECK_DIAG(e, "node[t].params.rate", "range.toml", 4, "expected integer in [1, 48000], got 0");
}

TEST_CASE("override values are checked like file values and located at the override", "[config][validator]") {
  TempDir tmp;
  auto file = tmp.write("ovr.toml", "[[node]]\nid = \"c\"\nplugin = \"test.counter\"\n");
  auto loaded = vita::core::load_pipeline(file, {"c.burst=fast", "c.count=5"});
  REQUIRE(loaded.ok());
  PluginRegistry reg({VITA_TEST_PLUGIN_DIR});
  auto v = vita::core::validate(loaded.spec, reg);
  REQUIRE(v.errors.size() == 1);
  CHECK(v.errors[0].key == "node[c].params.burst");
  CHECK(v.errors[0].str().find(
            "--set c.burst=fast: error: node[c].params.burst: expected integer in [1, 100000], got \"fast\"") == 0);
}

TEST_CASE("wiring: ports, producers and required inputs", "[config][validator]") {
  TempDir tmp;
  auto c = check(tmp, "wiring.toml", R"([[node]]
id = "counter"
plugin = "test.counter"

[[node]]
id = "t"
plugin = "test.typed"
params = { threshold = 0.5 }
inputs = { audio = "counter/out", video = "counter/out" }

[[node]]
id = "t2"
plugin = "test.typed"
params = { threshold = 0.5 }
inputs = { text = "ghost/text" }

[[node]]
id = "t3"
plugin = "test.typed"
params = { threshold = 0.5 }
inputs = { text = "counter/text" }

[[node]]
id = "sink"
plugin = "test.sink"
inputs = { in = "t/events" }

[[node]]
id = "lonely"
plugin = "test.sink"
)");
  const auto& e = c.validated.errors;
  INFO(vita::test::dump(e));
  CHECK(e.size() == 6);
  CHECK_DIAG(e, "node[t].inputs.audio", "wiring.toml", 9,
             "'counter/out' produces 'record' but input 'audio' of 't' takes 'audio'");
  CHECK_DIAG(e, "node[t].inputs.video", "wiring.toml", 9,
             "plugin 'test.typed' has no input 'video'; inputs: text, audio");
  CHECK_DIAG(e, "node[t].inputs.text", "wiring.toml", 5,
             "required input 'text' (text) of plugin 'test.typed' is not wired");
  CHECK_DIAG(e, "node[t2].inputs.text", "wiring.toml", 15,
             "unknown node 'ghost' in 'ghost/text'; nodes: counter, t, t2, t3, sink, lonely");
  CHECK_DIAG(e, "node[t3].inputs.text", "wiring.toml", 21,
             "node 'counter' (test.counter) has no output 'text'; outputs: out");
  CHECK_DIAG(e, "node[lonely].inputs.in", "wiring.toml", 28,
             "required input 'in' (any) of plugin 'test.sink' is not wired");
  // Parameters resolved fine, so the nodes are still usable for tools like `vita graph`.
  CHECK(c.validated.nodes.count("t") == 1);
}

TEST_CASE("calls: services, offers, types and required calls", "[config][validator]") {
  TempDir tmp;
  auto c = check(tmp, "calls.toml", R"([[node]]
id = "echo"
plugin = "test.echo"

[[node]]
id = "t"
plugin = "test.typed"
params = { threshold = 0.5 }
inputs = { text = "tree/status" }
calls = { decide = "echo/echo", ask = "echo/echo" }

[[node]]
id = "c1"
plugin = "test.caller"
calls = { target = "t/classify" }

[[node]]
id = "c2"
plugin = "test.caller"
calls = { target = "echo/shout" }

[[node]]
id = "c3"
plugin = "test.caller"
calls = { target = "nobody/echo" }

[[node]]
id = "c4"
plugin = "test.caller"

[[node]]
id = "c5"
plugin = "test.caller"
calls = { target = "echo/echo" }

[tree]
root = "ok"
[tree.nodes.ok]
type = "AlwaysSuccess"
)");
  const auto& e = c.validated.errors;
  INFO(vita::test::dump(e));
  // decide: echo replies record, decide expects action.
  CHECK_DIAG(e, "node[t].calls.decide", "calls.toml", 10,
             "reply type mismatch: 'echo/echo' replies 'record' but 'decide' expects 'action'");
  CHECK_DIAG(e, "node[t].calls.ask", "calls.toml", 10, "plugin 'test.typed' calls no service 'ask'; it calls: decide");
  // c1 sends record to a service taking text and replying event: both directions differ.
  int c1 = 0;
  for (const auto& d : e)
    if (d.key == "node[c1].calls.target") {
      ++c1;
      CHECK(d.loc.line == 15);
    }
  CHECK(c1 == 2);
  CHECK(vita::test::dump(e).find("request type mismatch: 'target' sends 'record' but 't/classify' takes 'text'") !=
        std::string::npos);
  CHECK_DIAG(e, "node[c2].calls.target", "calls.toml", 20,
             "node 'echo' (test.echo) offers no service 'shout'; it offers: echo");
  CHECK_DIAG(e, "node[c3].calls.target", "calls.toml", 25, "unknown node 'nobody'");
  CHECK_DIAG(e, "node[c4].calls.target", "calls.toml", 27,
             "required call 'target' (record -> record) of plugin 'test.caller' is not wired");
  // The built-in status topic is a record.
  CHECK_DIAG(e, "node[t].inputs.text", "calls.toml", 9,
             "'tree/status' produces 'record' but input 'text' of 't' takes 'text'");
  CHECK(e.size() == 8);
  CHECK(c.validated.nodes.count("c5") == 1);
}

TEST_CASE("tree topics, subscriptions and services are checked against the nodes", "[config][validator]") {
  TempDir tmp;
  auto c = check(tmp, "tree.toml", R"([pipeline]
leaf_plugins = ["test.leaves"]

[[node]]
id = "counter"
plugin = "test.counter"

[[node]]
id = "echo"
plugin = "test.echo"

[[node]]
id = "t"
plugin = "test.typed"
params = { threshold = 0.5 }
inputs = { text = "tree/say", audio = "tree/say" }

[[node]]
id = "s1"
plugin = "test.sink"
inputs = { in = "tree/status" }

[[node]]
id = "s2"
plugin = "test.sink"
inputs = { in = "tree/nothing" }

[tree]
root = "main"

[tree.nodes.main]
type = "Sequence"
children = [
  { type = "Publish", topic = "say", message = "text" },
  { type = "WaitMessage", topic = "counter/out" },
  { type = "WaitMessage", topic = "counter/nope" },
  { type = "WaitMessage", topic = "ghost/out" },
  { type = "WaitMessage", topic = "tree/say" },
  { type = "CallService", service = "echo/echo" },
  { type = "CallService", service = "echo/missing" },
  { type = "CallService", service = "t/classify", message = "record" },
  { type = "CountTicks", ticks = 2 },
]
)");
  const auto& e = c.validated.errors;
  const std::string all = vita::test::dump(e);
  INFO(all);
  CHECK_DIAG(e, "node[t].inputs.audio", "tree.toml", 16,
             "'tree/say' produces 'text' but input 'audio' of 't' takes 'audio'");
  CHECK_DIAG(e, "node[s2].inputs.in", "tree.toml", 26,
             "the tree publishes no topic 'nothing'; it publishes: say, status");
  CHECK(all.find("tree.toml:36:35: error: tree: the tree waits on 'counter/nope': node 'counter' (test.counter) has no "
                 "output 'nope'") != std::string::npos);
  CHECK(all.find("tree.toml:37:35: error: tree: the tree waits on 'ghost/out': unknown node 'ghost'") !=
        std::string::npos);
  CHECK(all.find("tree.toml:40:37: error: tree: the tree calls 'echo/missing': node 'echo' (test.echo) offers no "
                 "service 'missing'") != std::string::npos);
  CHECK(all.find("tree.toml:41:37: error: tree: the tree calls 't/classify': request type mismatch: the tree sends "
                 "'record' but 't/classify' takes 'text'") != std::string::npos);
  CHECK(e.size() == 6);
  CHECK(c.validated.tree_outputs == std::map<std::string, std::string>{{"say", "text"}, {"status", "record"}});
}

TEST_CASE("leaf types come from the nodes' plugins and leaf_plugins", "[config][validator]") {
  TempDir tmp;
  const std::string tree = R"(
[tree]
root = "count"
[tree.nodes.count]
type = "CountTicks"
ticks = 0
)";
  SECTION("without the plugin the leaf type is unknown") {
    auto c = check(tmp, "noleaf.toml", tree);
    REQUIRE(c.validated.errors.size() == 1);
    CHECK_DIAG(c.validated.errors, "tree.nodes.count.type", "noleaf.toml", 5, "unknown node type 'CountTicks'");
  }
  SECTION("through leaf_plugins its arguments are checked") {
    auto c = check(tmp, "leafp.toml", "[pipeline]\nleaf_plugins = [\"test.leaves\"]\n" + tree);
    REQUIRE(c.validated.errors.size() == 1);
    CHECK_DIAG(c.validated.errors, "tree.nodes.count.ticks", "leafp.toml", 8, "expected integer >= 1, got 0");
  }
  SECTION("through a node using the plugin") {
    auto c = check(tmp, "leafn.toml", "[[node]]\nid = \"l\"\nplugin = \"test.leaves\"\n" + tree);
    REQUIRE(c.validated.errors.size() == 1);
    CHECK(c.validated.errors[0].key == "tree.nodes.count.ticks");
  }
  SECTION("an unknown leaf plugin is reported") {
    auto c = check(tmp, "leafx.toml", "[pipeline]\nleaf_plugins = [\"test.nope\"]\n" + tree);
    const auto* d = vita::test::with_key(c.validated.errors, "pipeline.leaf_plugins");
    REQUIRE(d);
    CHECK(d->message.find("unknown plugin 'test.nope'; available: ") != std::string::npos);
  }
}

TEST_CASE("problems the loader reported are not reported again", "[config][validator]") {
  TempDir tmp;
  auto file = tmp.write("again.toml", R"([[node]]
id = "a"
plugin = "test.counter"

[[node]]
id = "a"
plugin = "test.sink"

[[node]]
id = "b"

[tree]
root = "main"
[tree.nodes.main]
ms = 3
)");
  auto loaded = vita::core::load_pipeline(file);
  INFO(vita::test::dump(loaded.errors));
  CHECK(loaded.errors.size() == 3);  // duplicate id, missing plugin, missing type
  PluginRegistry reg({VITA_TEST_PLUGIN_DIR});
  auto v = vita::core::validate(loaded.spec, reg);
  INFO(vita::test::dump(v.errors));
  CHECK(v.errors.empty());
  CHECK(v.nodes.count("a") == 1);
  CHECK(v.nodes.at("a").library->contract().name == "test.counter");
}

TEST_CASE("structural errors in the fixture file are not repeated by validation", "[config][validator]") {
  auto loaded = vita::core::load_pipeline(fs::path(VITA_SOURCE_DIR) / "tests/fixtures/config/many_errors.toml");
  REQUIRE(loaded.errors.size() == 8);
  PluginRegistry reg({VITA_TEST_PLUGIN_DIR});
  auto v = vita::core::validate(loaded.spec, reg);
  // The bad wiring string, the mistyped root and the child without type were the loader's;
  // test.typed's required threshold is there, so nothing is left for validation.
  INFO(vita::test::dump(v.errors));
  CHECK(v.errors.empty());
}

TEST_CASE("the fixture pipeline with includes validates cleanly", "[config][validator]") {
  const fs::path dir = fs::weakly_canonical(fs::path(VITA_SOURCE_DIR) / "tests/fixtures/config/merge");
  auto loaded = vita::core::load_pipeline(dir / "top.toml", {"counter.rate_hz=5"});
  REQUIRE(loaded.ok());
  PluginRegistry reg({VITA_TEST_PLUGIN_DIR});
  auto v = vita::core::validate(loaded.spec, reg);
  INFO(vita::test::dump(v.errors));
  REQUIRE(v.ok());
  CHECK(v.nodes.size() == 3);
  CHECK(v.nodes.at("counter").params.get<double>("rate_hz") == 5.0);
  CHECK(v.nodes.at("counter").params.get<std::string>("ack_file") == "acks.txt");
  CHECK(v.nodes.at("typed").params.get<std::string>("model") == (dir / "models/typed.bin").string());
  CHECK(v.tree_outputs.at("say") == "text");
}

TEST_CASE("a path starting with {records} or {models} lies under the pipeline's directory", "[config][validator]") {
  TempDir tmp;
  // Two test.typed nodes, "a" and "b", with these `model` paths, fed by the tree.
  auto two_models = [](const std::string& a, const std::string& b) {
    std::string text;
    for (const auto& [id, model] : {std::pair{"a", a}, std::pair{"b", b}})
      text += std::string("[[node]]\nid = \"") + id +
              "\"\nplugin = \"test.typed\"\nparams = { threshold = 1, model = \"" + model +
              "\" }\ninputs = { text = \"tree/say\" }\n";
    return text + "[tree]\nroot = \"say\"\n[tree.nodes.say]\ntype = \"Publish\"\ntopic = \"say\"\nmessage = \"text\"\n";
  };
  const std::string nodes = two_models("{records}/faces/actions.jsonl", "{models}");
  auto c = check(tmp, "p/nodes.toml", nodes);
  INFO(vita::test::dump(c.validated.errors));
  REQUIRE(c.validated.ok());
  CHECK(c.validated.nodes.at("a").params.get<std::string>("model") ==
        (fs::current_path() / "records/faces/actions.jsonl").string());
  CHECK(c.validated.nodes.at("b").params.get<std::string>("model") == (fs::current_path() / "models").string());

  auto moved = check(tmp, "p/moved.toml", "[pipeline]\nrecords = \"../lab\"\n" + nodes);
  REQUIRE(moved.validated.ok());
  CHECK(moved.validated.nodes.at("a").params.get<std::string>("model") ==
        (fs::weakly_canonical(tmp.path()) / "lab/faces/actions.jsonl").string());

  // Only a whole first component is a placeholder; anything else in braces is refused.
  auto typo = check(tmp, "p/typo.toml", two_models("{record}/x.bin", "{records}x.bin"));
  REQUIRE(typo.validated.errors.size() == 2);
  CHECK_DIAG(typo.validated.errors, "node[a].params.model", "typo.toml", 4,
             "\"{record}/x.bin\": a path may start with {records} or {models}, the pipeline's directories");
  CHECK_DIAG(typo.validated.errors, "node[b].params.model", "typo.toml", 9,
             "\"{records}x.bin\": a path may start with {records} or {models}, the pipeline's directories");
}

TEST_CASE("a service's accepted values are checked against every value the tree can send it",
          "[config][validator][accepts]") {
  // test.decided_language accepts action summarise, follow_up, new_episode or repair;
  // test.chooser says its decisions carry summarise, follow_up or celebrate.
  TempDir tmp;
  auto c = check(tmp, "kinds.toml", R"([blackboard]
start_kind = "first_question"

[[node]]
id = "language"
plugin = "test.decided_language"

[[node]]
id = "policy"
plugin = "test.chooser"

[tree]
root = "flow"

[tree.nodes.flow]
type = "Sequence"
children = [
  { type = "CallService", service = "language/generate", body = { fields = { action = "summarise" } } },
  { type = "CallService", service = "language/generate", body = { fields = { action = "introduction" } } },
  { type = "SetBlackboard", key = "kind", value = "repair" },
  { type = "SetBlackboard", key = "kind", value = "explanation" },
  { type = "CallService", service = "language/generate", body = { fields = { action = "{kind}" } } },
  { type = "CallService", service = "policy/decide", store = "decision" },
  { type = "CallService", service = "language/generate", body = { fields = { action = "{decision.action}" } } },
  { type = "CallService", service = "language/generate", body = { fields = { action = "{start_kind}" } } },
  { type = "SetBlackboard", key = "line", value = { meta = { kind = "closing" } } },
  { type = "CallService", service = "language/generate", body = { fields = { action = "{line.meta.kind}" } } },
  { type = "CallService", service = "language/generate", body = { fields = { action = "x{kind}" } } },
]
)");
  const auto& errors = c.validated.errors;
  INFO(vita::test::dump(errors));
  CHECK(errors.size() == 5);
  CHECK_DIAG(errors, "tree.nodes.flow[1].body.fields.action", "kinds.toml", 19,
             "node 'language' (test.decided_language) cannot serve action \"introduction\", which the tree asks "
             "'language/generate' for here (tree node flow[1]); 'generate' accepts action: summarise, follow_up, "
             "new_episode, repair");
  CHECK_DIAG(errors, "tree.nodes.flow[4].body.fields.action", "kinds.toml", 22, "cannot serve action \"explanation\"");
  CHECK_DIAG(errors, "tree.nodes.flow[4].body.fields.action", "kinds.toml", 22,
             "{kind} is set to \"explanation\" at kinds.toml:21 (tree node flow[3])");
  CHECK_DIAG(errors, "tree.nodes.flow[6].body.fields.action", "kinds.toml", 24, "cannot serve action \"celebrate\"");
  CHECK_DIAG(errors, "tree.nodes.flow[6].body.fields.action", "kinds.toml", 24,
             "'policy/decide' (test.chooser) returns, stored at kinds.toml:23 (tree node flow[5])");
  CHECK_DIAG(errors, "tree.nodes.flow[7].body.fields.action", "kinds.toml", 25,
             "cannot serve action \"first_question\"");
  CHECK_DIAG(errors, "tree.nodes.flow[7].body.fields.action", "kinds.toml", 25, "[blackboard]");
  CHECK_DIAG(errors, "tree.nodes.flow[9].body.fields.action", "kinds.toml", 27, "cannot serve action \"closing\"");
  // Accepted values (summarise, repair, follow_up) and values the tree builds from text are not
  // reported.
  for (const auto& e : errors) {
    CHECK(e.message.find("\"repair\"") == std::string::npos);
    CHECK(e.message.find("\"follow_up\"") == std::string::npos);
    CHECK(e.key.find("flow[10]") == std::string::npos);
  }
}
