#include "config_helpers.hpp"

#include <vita/core/pipeline_loader.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <map>

using vita::core::InputSpec;
using vita::core::load_pipeline;
using vita::test::TempDir;
namespace fs = std::filesystem;

namespace {
const fs::path kFixtures = fs::path(VITA_SOURCE_DIR) / "tests/fixtures/config";

std::vector<std::string> node_ids(const vita::core::PipelineSpec& spec) {
  std::vector<std::string> ids;
  for (const auto& n : spec.nodes) ids.push_back(n.id);
  return ids;
}
}  // namespace

TEST_CASE("a minimal file loads with the documented defaults", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("min.toml", R"([[node]]
id = "a"
plugin = "test.counter"
)");
  auto r = load_pipeline(file);
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  CHECK(r.spec.name == "pipeline");
  CHECK(r.spec.tick_hz == 10.0);
  CHECK(r.spec.transport == vita::core::Transport::inproc);
  CHECK(r.spec.on_failure == vita::core::FailurePolicy::stop);
  CHECK(r.spec.stop_deadline_ms == 2000);
  CHECK_FALSE(r.spec.tree.present);
  REQUIRE(r.spec.nodes.size() == 1);
  CHECK(r.spec.nodes[0].plugin == "test.counter");
  CHECK(r.spec.nodes[0].loc.line == 1);
  CHECK(r.spec.nodes[0].plugin_loc.line == 3);
  CHECK(r.spec.file.is_absolute());
  REQUIRE(r.spec.files.size() == 1);
}

TEST_CASE("every [pipeline] key is read", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("all.toml", R"([pipeline]
name = "demo"
tick_hz = 25
plugin_paths = ["lib", "/opt/vita/plugins"]
transport = "tcp"
tcp_host = "10.0.0.2"
on_failure = "continue"
stop_deadline_ms = 500
log_level = "debug"
leaf_plugins = ["test.leaves"]
)");
  auto r = load_pipeline(file);
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  CHECK(r.spec.name == "demo");
  CHECK(r.spec.tick_hz == 25.0);
  REQUIRE(r.spec.plugin_paths.size() == 2);
  CHECK(r.spec.plugin_paths[0] == fs::weakly_canonical(tmp.path()) / "lib");
  CHECK(r.spec.plugin_paths[1] == fs::path("/opt/vita/plugins"));
  CHECK(r.spec.transport == vita::core::Transport::tcp);
  CHECK(r.spec.tcp_host == "10.0.0.2");
  CHECK(r.spec.on_failure == vita::core::FailurePolicy::continue_running);
  CHECK(r.spec.stop_deadline_ms == 500);
  CHECK(r.spec.log_level == "debug");
  CHECK(r.spec.leaf_plugins == std::vector<std::string>{"test.leaves"});
}

TEST_CASE("a TOML syntax error is reported with file, line and column", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("syntax.toml", R"([pipeline]
name = "x"
tick_hz = = 3
)");
  auto r = load_pipeline(file);
  REQUIRE(r.errors.size() == 1);
  CHECK(vita::test::ends_with(r.errors[0].loc.file, "syntax.toml"));
  CHECK(r.errors[0].loc.line == 3);
  CHECK(r.errors[0].loc.column > 0);
  CHECK(r.errors[0].message.find("TOML syntax error") != std::string::npos);
  CHECK(r.errors[0].str().find("syntax.toml:3:") != std::string::npos);
}

TEST_CASE("a missing top-level file is one error naming it", "[config][loader]") {
  TempDir tmp;
  auto r = load_pipeline(tmp.path() / "nope.toml");
  REQUIRE(r.errors.size() == 1);
  CHECK(vita::test::ends_with(r.errors[0].loc.file, "nope.toml"));
  CHECK(r.errors[0].message.find("cannot read") != std::string::npos);
}

TEST_CASE("sections of the wrong shape are reported", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("shape.toml", R"(include = 5
pipeline = "fast"
blackboard = 1
tree = []
[node]
id = "a"
)");
  auto r = load_pipeline(file);
  CHECK(r.errors.size() == 5);
  CHECK_DIAG(r.errors, "include", "shape.toml", 1, "expected a list of file names, got 5");
  CHECK_DIAG(r.errors, "pipeline", "shape.toml", 2, "expected a table [pipeline]");
  CHECK_DIAG(r.errors, "blackboard", "shape.toml", 3, "expected a table [blackboard]");
  CHECK_DIAG(r.errors, "tree", "shape.toml", 4, "expected a table [tree]");
  CHECK_DIAG(r.errors, "node", "shape.toml", 5, "expected an array of tables ([[node]] sections)");
}

TEST_CASE("unknown keys are reported with the allowed ones", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("unknown.toml", R"([pipeline]
name = "x"
tickhz = 5
[[node]]
id = "a"
plugin = "test.typed"
param = { threshold = 1 }
[tree]
root = "r"
rot = 1
[tree.nodes.r]
type = "AlwaysSuccess"
[extras]
x = 1
)");
  auto r = load_pipeline(file);
  CHECK(r.errors.size() == 4);
  CHECK_DIAG(r.errors, "pipeline.tickhz", "unknown.toml", 3, "unknown key; allowed: name, tick_hz, plugin_paths");
  CHECK_DIAG(r.errors, "node[a].param", "unknown.toml", 7, "allowed: id, plugin, log_level, params, inputs, calls");
  CHECK_DIAG(r.errors, "tree.rot", "unknown.toml", 10, "allowed: root, nodes");
  CHECK_DIAG(r.errors, "extras", "unknown.toml", 13, "allowed: include, pipeline, blackboard, node, wire, tree");
}

TEST_CASE("mistyped format values are all reported with what was expected", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("types.toml", R"([pipeline]
tick_hz = "fast"
transport = "udp"
on_failure = "retry"
stop_deadline_ms = -1
plugin_paths = "lib"
log_level = "loud"
name = 3
[[node]]
id = "a"
plugin = "p"
inputs = { x = { from = "b/y", queue = 0, policy = "fifo" }, z = { from = "b/y", size = 2 } }
log_level = 1
)");
  auto r = load_pipeline(file);
  INFO(vita::test::dump(r.errors));
  CHECK(r.errors.size() == 11);
  CHECK_DIAG(r.errors, "pipeline.tick_hz", "types.toml", 2, R"(expected number in [0.1, 10000], got "fast")");
  CHECK_DIAG(r.errors, "pipeline.transport", "types.toml", 3, R"(expected one of "inproc", "ipc", "tcp", got "udp")");
  CHECK_DIAG(r.errors, "pipeline.on_failure", "types.toml", 4, R"(expected one of "stop", "continue", got "retry")");
  CHECK_DIAG(r.errors, "pipeline.stop_deadline_ms", "types.toml", 5, "expected integer in [0, 600000], got -1");
  CHECK_DIAG(r.errors, "pipeline.plugin_paths", "types.toml", 6, R"(expected list of strings, got "lib")");
  CHECK_DIAG(r.errors, "pipeline.log_level", "types.toml", 7, R"(expected one of "trace", "debug", "info")");
  CHECK_DIAG(r.errors, "pipeline.name", "types.toml", 8, "expected string, got 3");
  CHECK_DIAG(r.errors, "node[a].inputs.x.queue", "types.toml", 12, "expected integer in [1, 1000000], got 0");
  CHECK_DIAG(r.errors, "node[a].inputs.x.policy", "types.toml", 12,
             R"(expected one of "drop_oldest", "block", got "fifo")");
  CHECK_DIAG(r.errors, "node[a].inputs.z.size", "types.toml", 12, "unknown key; allowed: from, queue, policy");
  CHECK_DIAG(r.errors, "node[a].log_level", "types.toml", 13, "expected string, got 1");
  // A mistyped value leaves the default in place rather than half a value.
  CHECK(r.spec.tick_hz == 10.0);
  CHECK(r.spec.transport == vita::core::Transport::inproc);
  // Reported in the order they appear in the file, whatever order TOML tables keep keys in.
  for (std::size_t i = 1; i < r.errors.size(); ++i) {
    INFO(r.errors[i].str());
    CHECK(std::make_pair(r.errors[i - 1].loc.line, r.errors[i - 1].loc.column) <=
          std::make_pair(r.errors[i].loc.line, r.errors[i].loc.column));
  }
}

TEST_CASE("tick_hz must be positive (and in range: test_limits.cpp)", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("hz.toml", "[pipeline]\ntick_hz = 0\n");
  auto r = load_pipeline(file);
  CHECK_DIAG(r.errors, "pipeline.tick_hz", "hz.toml", 2, "expected number in [0.1, 10000], got 0");
  auto ok = load_pipeline(tmp.write("hz2.toml", "[pipeline]\ntick_hz = 2.5\n"));
  REQUIRE(ok.ok());
  CHECK(ok.spec.tick_hz == 2.5);
}

TEST_CASE("nodes without id or plugin are reported", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("missing.toml", R"([[node]]
plugin = "p"

[[node]]
id = "b"

[[node]]
id = "bad/id"
plugin = "p"

[[node]]
id = "tree"
plugin = "p"
)");
  auto r = load_pipeline(file);
  CHECK(r.errors.size() == 4);
  CHECK_DIAG(r.errors, "node[0]", "missing.toml", 1, "missing required key 'id'");
  CHECK_DIAG(r.errors, "node[b]", "missing.toml", 4, "missing required key 'plugin'");
  CHECK_DIAG(r.errors, "node[2].id", "missing.toml", 8, R"(got "bad/id")");
  CHECK_DIAG(r.errors, "node[3].id", "missing.toml", 12, "reserved");
}

TEST_CASE("a duplicate node id says where the first one is", "[config][loader]") {
  TempDir tmp;
  SECTION("in one file") {
    auto file = tmp.write("dup.toml", R"([[node]]
id = "a"
plugin = "p"

[[node]]
id = "a"
plugin = "q"
)");
    auto r = load_pipeline(file);
    REQUIRE(r.errors.size() == 1);
    CHECK_DIAG(r.errors, "node[a].id", "dup.toml", 6, "duplicate node id \"a\" (first defined at ");
    CHECK(r.errors[0].message.find("dup.toml:2:6") != std::string::npos);
    REQUIRE(r.spec.nodes.size() == 1);
    CHECK(r.spec.nodes[0].plugin == "p");
  }
  SECTION("across an include") {
    tmp.write("base.toml", "[[node]]\nid = \"a\"\nplugin = \"p\"\n");
    auto file = tmp.write("top.toml", "include = [\"base.toml\"]\n[[node]]\nid = \"a\"\nplugin = \"q\"\n");
    auto r = load_pipeline(file);
    REQUIRE(r.errors.size() == 1);
    CHECK_DIAG(r.errors, "node[a].id", "top.toml", 3, "duplicate node id");
    CHECK(r.errors[0].message.find("base.toml:2:6") != std::string::npos);
  }
}

TEST_CASE("malformed wiring strings are reported", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("wiring.toml", R"([[node]]
id = "a"
plugin = "p"
inputs = { text = "mic", audio = "a/b/c", video = { queue = 2 }, ok = "mic/out" }
calls = { decide = "policy", other = 5, fine = "policy/decide" }
)");
  auto r = load_pipeline(file);
  CHECK(r.errors.size() == 5);
  CHECK_DIAG(r.errors, "node[a].inputs.text", "wiring.toml", 4, R"(expected "node_id/port", got "mic")");
  CHECK_DIAG(r.errors, "node[a].inputs.audio", "wiring.toml", 4, R"(expected "node_id/port", got "a/b/c")");
  CHECK_DIAG(r.errors, "node[a].inputs.video", "wiring.toml", 4, "missing required key 'from'");
  CHECK_DIAG(r.errors, "node[a].calls.decide", "wiring.toml", 5, R"(expected "node_id/service", got "policy")");
  CHECK_DIAG(r.errors, "node[a].calls.other", "wiring.toml", 5, "got 5");
  REQUIRE(r.spec.nodes.size() == 1);
  const auto& n = r.spec.nodes[0];
  // Malformed entries stay, with no producer, so that the port still counts as wired.
  REQUIRE(n.inputs.size() == 4);
  for (const auto& in : n.inputs) {
    INFO(in.port);
    if (in.port == "ok") {
      CHECK(in.from_node == "mic");
      CHECK(in.from_port == "out");
    } else {
      CHECK(in.from_node.empty());
    }
  }
  REQUIRE(n.calls.size() == 3);
  for (const auto& c : n.calls) {
    INFO(c.service);
    if (c.service == "fine") {
      CHECK(c.to_node == "policy");
      CHECK(c.to_service == "decide");
    } else {
      CHECK(c.to_node.empty());
    }
  }
}

TEST_CASE("inputs with queue settings and calls are read", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("inputs.toml", R"([[node]]
id = "a"
plugin = "p"
log_level = "warn"
inputs = { text = { from = "src/out", queue = 4, policy = "block" }, audio = "mic/audio" }
calls = { decide = "policy/choose" }
)");
  auto r = load_pipeline(file);
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  const auto& n = r.spec.nodes.at(0);
  CHECK(n.log_level == "warn");
  REQUIRE(n.inputs.size() == 2);
  auto text = std::find_if(n.inputs.begin(), n.inputs.end(), [](auto& i) { return i.port == "text"; });
  auto audio = std::find_if(n.inputs.begin(), n.inputs.end(), [](auto& i) { return i.port == "audio"; });
  REQUIRE(text != n.inputs.end());
  REQUIRE(audio != n.inputs.end());
  CHECK(text->from_node == "src");
  CHECK(text->queue_size == 4);
  CHECK(text->policy == vita::core::QueuePolicy::block);
  CHECK(text->loc.line == 5);
  CHECK(audio->queue_size == 16);
  CHECK(audio->policy == vita::core::QueuePolicy::drop_oldest);
  REQUIRE(n.calls.size() == 1);
  CHECK(n.calls[0].service == "decide");
  CHECK(n.calls[0].to_service == "choose");
  CHECK(n.calls[0].loc.line == 6);
}

TEST_CASE("node params keep their value, location and directory", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("sub/params.toml", R"([[node]]
id = "a"
plugin = "p"
[node.params]
threshold = 0.5
rate = 16000
labels = ["x", "y"]
extra = { depth = 2, name = "n" }
)");
  auto r = load_pipeline(file);
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  const auto& p = r.spec.nodes.at(0).params;
  REQUIRE(p.size() == 4);
  CHECK(p.at("threshold").value.is_number_float());
  CHECK(p.at("rate").value.is_number_integer());
  CHECK(p.at("rate").value == 16000);
  CHECK(p.at("labels").value == nlohmann::json::array({"x", "y"}));
  CHECK(p.at("extra").value == nlohmann::json{{"depth", 2}, {"name", "n"}});
  CHECK(p.at("rate").loc.line == 6);
  CHECK(p.at("rate").loc.column == 8);
  CHECK(vita::test::ends_with(p.at("rate").loc.file, "params.toml"));
  CHECK(p.at("rate").base_dir == fs::weakly_canonical(tmp.path() / "sub"));
}

TEST_CASE("a missing include names the including file and line", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("top.toml", R"([pipeline]
name = "t"
include = 1
)");
  // `include` inside [pipeline] is an unknown pipeline key; the real one is top-level.
  auto r0 = load_pipeline(file);
  CHECK_DIAG(r0.errors, "pipeline.include", "top.toml", 3, "unknown key");

  auto file2 = tmp.write("top2.toml", R"(include = [
  "there.toml",
  "gone.toml",
]
[pipeline]
name = "t"
)");
  tmp.write("there.toml", "[blackboard]\nx = 1\n");
  auto r = load_pipeline(file2);
  REQUIRE(r.errors.size() == 1);
  CHECK_DIAG(r.errors, "include[1]", "top2.toml", 3, "\"gone.toml\" not found");
  CHECK(r.errors[0].message.find("included from") != std::string::npos);
  CHECK(r.errors[0].message.find("top2.toml:3") != std::string::npos);
  // The rest of the file and the other include are still read.
  CHECK(r.spec.name == "t");
  CHECK(r.spec.blackboard.value("x", 0) == 1);
}

TEST_CASE("include cycles are reported with the chain", "[config][loader]") {
  TempDir tmp;
  SECTION("a file including itself") {
    auto file = tmp.write("self.toml", "\ninclude = [\"self.toml\"]\n");
    auto r = load_pipeline(file);
    REQUIRE(r.errors.size() == 1);
    CHECK_DIAG(r.errors, "include[0]", "self.toml", 2, "includes itself");
  }
  SECTION("through other files") {
    auto a = tmp.write("a.toml", "include = [\"b.toml\"]\n");
    tmp.write("b.toml", "include = [\"sub/c.toml\"]\n");
    tmp.write("sub/c.toml", "# back up\ninclude = [\"../a.toml\"]\n");
    auto r = load_pipeline(a);
    REQUIRE(r.errors.size() == 1);
    CHECK_DIAG(r.errors, "include[0]", "c.toml", 2, "include cycle: a.toml -> b.toml -> c.toml -> a.toml");
  }
  SECTION("a file reached twice without a cycle is read once") {
    tmp.write("common.toml", "[[node]]\nid = \"shared\"\nplugin = \"p\"\n");
    tmp.write("left.toml", "include = [\"common.toml\"]\n");
    tmp.write("right.toml", "include = [\"common.toml\"]\n");
    auto top = tmp.write("top.toml", "include = [\"left.toml\", \"right.toml\"]\n");
    auto r = load_pipeline(top);
    INFO(vita::test::dump(r.errors));
    REQUIRE(r.ok());
    CHECK(node_ids(r.spec) == std::vector<std::string>{"shared"});
    CHECK(r.spec.files.size() == 4);
  }
}

TEST_CASE("includes merge: includes first, the including file wins", "[config][loader]") {
  auto r = load_pipeline(kFixtures / "merge/top.toml");
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  const fs::path inc_dir = fs::weakly_canonical(kFixtures / "merge/inc");
  REQUIRE(r.spec.files.size() == 2);
  CHECK(r.spec.files[0] == inc_dir / "base.toml");
  CHECK(r.spec.files[1] == fs::weakly_canonical(kFixtures / "merge/top.toml"));
  // [pipeline]: per key, the including file's value replaces the included one.
  CHECK(r.spec.name == "top");
  CHECK(r.spec.tick_hz == 5.0);
  REQUIRE(r.spec.plugin_paths.size() == 1);
  CHECK(r.spec.plugin_paths[0] == inc_dir / "plugins");
  // [blackboard]: per key too.
  CHECK(r.spec.blackboard["week"] == 2);
  CHECK(r.spec.blackboard["mood"] == "ok");
  CHECK(vita::test::ends_with(r.spec.blackboard_locs.at("week").file, "top.toml"));
  CHECK(vita::test::ends_with(r.spec.blackboard_locs.at("mood").file, "base.toml"));
  // [[node]]: concatenated, includes first; params remember their file's directory.
  CHECK(node_ids(r.spec) == std::vector<std::string>{"counter", "typed", "sink"});
  CHECK(r.spec.nodes[0].params.at("ack_file").base_dir == inc_dir);
  CHECK(r.spec.nodes[1].params.at("model").base_dir == fs::weakly_canonical(kFixtures / "merge"));
  // [tree]: nodes merged, the root from the last file setting it.
  CHECK(r.spec.tree.present);
  CHECK(r.spec.tree.root == "main");
  CHECK(r.spec.tree.nodes.count("idle") == 1);
  CHECK(r.spec.tree.nodes.count("main") == 1);
}

TEST_CASE("tree nodes: named, inline children and arguments", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("tree.toml", R"([tree]
root = "main"

[tree.nodes.main]
type = "Sequence"
children = ["greet", { type = "Wait", ms = 100 }, { type = "Retry", count = 2, child = { type = "Log", text = "hi" } }]

[tree.nodes.greet]
type = "Publish"
topic = "say"
body = { text = "hello", n = 1, f = 1.5, list = [1, 2.5, "x"], on = true }

[tree.nodes.wrap]
type = "Inverter"
child = "greet"
)");
  auto r = load_pipeline(file);
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  const auto& t = r.spec.tree;
  CHECK(t.present);
  CHECK(t.root == "main");
  CHECK(t.loc.line == 2);
  REQUIRE(t.nodes.size() == 6);
  const auto& main = t.nodes.at("main");
  CHECK(main.type == "Sequence");
  CHECK(main.children == std::vector<std::string>{"greet", "main[1]", "main[2]"});
  CHECK(main.args.empty());
  CHECK(main.loc.line == 4);
  const auto& wait = t.nodes.at("main[1]");
  CHECK(wait.type == "Wait");
  CHECK(wait.args["ms"].is_number_integer());
  CHECK(wait.args["ms"] == 100);
  CHECK(wait.arg_locs.at("ms").line == 6);
  const auto& retry = t.nodes.at("main[2]");
  CHECK(retry.children == std::vector<std::string>{"main[2][0]"});
  CHECK(t.nodes.at("main[2][0]").args["text"] == "hi");
  const auto& greet = t.nodes.at("greet");
  CHECK(greet.args["topic"] == "say");
  CHECK(greet.arg_locs.at("topic").line == 10);
  const auto& body = greet.args["body"];
  CHECK(body.is_object());
  CHECK(body["n"].is_number_integer());
  CHECK(body["f"].is_number_float());
  CHECK(body["f"] == 1.5);
  CHECK(body["on"] == true);
  CHECK(body["list"] == nlohmann::json::array({1, 2.5, "x"}));
  CHECK(t.nodes.at("wrap").children == std::vector<std::string>{"greet"});
}

TEST_CASE("tree structure errors", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("badtree.toml", R"([tree]
root = 3

[tree.nodes.a]
children = ["b"]

[tree.nodes.b]
type = "Inverter"
child = "a"
children = ["a"]

[tree.nodes.c]
type = "Sequence"
children = [1, { ms = 3 }]

[tree.nodes.d]
type = "Sequence"
children = "a"
)");
  auto r = load_pipeline(file);
  CHECK(r.errors.size() == 6);
  CHECK_DIAG(r.errors, "tree.root", "badtree.toml", 2, "expected the id of a node");
  CHECK_DIAG(r.errors, "tree.nodes.a", "badtree.toml", 4, "missing required key 'type'");
  CHECK_DIAG(r.errors, "tree.nodes.b.child", "badtree.toml", 9, "either 'children' or 'child'");
  CHECK_DIAG(r.errors, "tree.nodes.c.children[0]", "badtree.toml", 14, "expected a node id or an inline table");
  CHECK_DIAG(r.errors, "tree.nodes.c.children[1]", "badtree.toml", 14, "missing required key 'type'");
  CHECK_DIAG(r.errors, "tree.nodes.d.children", "badtree.toml", 18, "expected a list");
}

TEST_CASE("a [tree] needs a root from some file", "[config][loader]") {
  TempDir tmp;
  auto none = tmp.write("noroot.toml", "\n[tree.nodes.main]\ntype = \"AlwaysSuccess\"\n");
  auto r = load_pipeline(none);
  REQUIRE(r.errors.size() == 1);
  CHECK(r.errors[0].key == "tree.root");
  CHECK(r.errors[0].message.find("missing required key 'root'") != std::string::npos);
  CHECK(vita::test::ends_with(r.errors[0].loc.file, "noroot.toml"));

  auto top = tmp.write("top.toml", "include = [\"noroot.toml\"]\n[tree]\nroot = \"main\"\n");
  auto ok = load_pipeline(top);
  INFO(vita::test::dump(ok.errors));
  CHECK(ok.ok());
  CHECK(ok.spec.tree.root == "main");
}

TEST_CASE("a tree node defined in two files is a duplicate", "[config][loader]") {
  TempDir tmp;
  tmp.write("base.toml", "[tree.nodes.main]\ntype = \"AlwaysSuccess\"\n");
  auto top = tmp.write("top.toml",
                       "include = [\"base.toml\"]\n[tree]\nroot = \"main\"\n[tree.nodes.main]\ntype = \"Sequence\"\n");
  auto r = load_pipeline(top);
  REQUIRE(r.errors.size() == 1);
  CHECK_DIAG(r.errors, "tree.nodes.main", "top.toml", 4, "duplicate tree node id \"main\" (first defined at ");
  CHECK(r.errors[0].message.find("base.toml:1") != std::string::npos);
  CHECK(r.spec.tree.nodes.at("main").type == "AlwaysSuccess");
}

TEST_CASE("overrides (--set) set node params, pipeline and blackboard keys", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("ovr.toml", R"([pipeline]
tick_hz = 10
[blackboard]
week = 1
[[node]]
id = "coach"
plugin = "p"
params = { voice = "awb", rate = 8000 }
)");
  auto r = load_pipeline(file, {"coach.voice=slt", "coach.rate=16000", "coach.labels=[\"a\", \"b\"]",
                                "coach.model=models/m.bin", "coach.note=two words", "pipeline.tick_hz=20",
                                "pipeline.transport=ipc", "blackboard.week=3", "blackboard.name=\"Ann\""});
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  const auto& p = r.spec.nodes.at(0).params;
  CHECK(p.at("voice").value == "slt");
  CHECK(p.at("rate").value.is_number_integer());
  CHECK(p.at("rate").value == 16000);
  CHECK(p.at("labels").value == nlohmann::json::array({"a", "b"}));
  CHECK(p.at("note").value == "two words");
  CHECK(p.at("voice").loc.file == "--set coach.voice=slt");
  CHECK(p.at("model").base_dir == fs::current_path());
  CHECK(r.spec.tick_hz == 20.0);
  CHECK(r.spec.transport == vita::core::Transport::ipc);
  CHECK(r.spec.blackboard["week"] == 3);
  CHECK(r.spec.blackboard["name"] == "Ann");
}

TEST_CASE("bad --set overrides are errors naming the override", "[config][loader]") {
  TempDir tmp;
  auto file = tmp.write("ovr.toml", "[[node]]\nid = \"coach\"\nplugin = \"p\"\n");
  auto r = load_pipeline(file, {"ghost.voice=slt", "pipeline.transport=udp", "pipeline.speed=3", "novalue", "coach=3"});
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.errors.size() == 5);
  auto find = [&](const std::string& o) -> const vita::core::Diagnostic* {
    for (const auto& e : r.errors)
      if (e.loc.file == "--set " + o) return &e;
    return nullptr;
  };
  REQUIRE(find("ghost.voice=slt"));
  CHECK(find("ghost.voice=slt")->message.find("unknown node \"ghost\"") != std::string::npos);
  CHECK(find("ghost.voice=slt")->message.find("nodes: coach") != std::string::npos);
  CHECK(find("ghost.voice=slt")->str().find("--set ghost.voice=slt") == 0);
  REQUIRE(find("pipeline.transport=udp"));
  CHECK(find("pipeline.transport=udp")->key == "pipeline.transport");
  CHECK(find("pipeline.transport=udp")->message.find(R"(got "udp")") != std::string::npos);
  REQUIRE(find("pipeline.speed=3"));
  CHECK(find("pipeline.speed=3")->message.find("unknown pipeline key") != std::string::npos);
  REQUIRE(find("novalue"));
  REQUIRE(find("coach=3"));
  CHECK(find("coach=3")->message.find("expected node_id.param=value") != std::string::npos);
}

TEST_CASE("a file with problems of every kind reports all of them", "[config][loader]") {
  auto r = load_pipeline(kFixtures / "many_errors.toml");
  INFO(vita::test::dump(r.errors));
  CHECK(r.errors.size() == 8);
  CHECK_DIAG(r.errors, "include[0]", "many_errors.toml", 3, "not found");
  CHECK_DIAG(r.errors, "pipeline.tick_hz", "many_errors.toml", 6, R"(got "fast")");
  CHECK_DIAG(r.errors, "pipeline.colour", "many_errors.toml", 7, "unknown key");
  CHECK_DIAG(r.errors, "node[0]", "many_errors.toml", 9, "missing required key 'id'");
  CHECK_DIAG(r.errors, "node[a].inputs.text", "many_errors.toml", 16, R"(got "nowhere")");
  CHECK_DIAG(r.errors, "node[a].id", "many_errors.toml", 19, "duplicate node id");
  CHECK_DIAG(r.errors, "tree.nodes.main.children[0]", "many_errors.toml", 25, "missing required key 'type'");
  CHECK_DIAG(r.errors, "tree.root", "many_errors.toml", 22, "expected the id");
}

TEST_CASE("[wire.<id>] adds inputs to a node defined in another file", "[config][loader][wiring]") {
  TempDir tmp;
  tmp.write("shared.toml", "[[node]]\nid = \"session\"\nplugin = \"p\"\ninputs = { log = \"a/out\" }\n");
  SECTION("the inputs join the node, after its own") {
    auto file = tmp.write("top.toml", R"(include = ["shared.toml"]
[[node]]
id = "face"
plugin = "q"

[wire.session]
valence = "face/valence"
rupture = { from = "face/rupture", queue = 64 }
)");
    auto r = load_pipeline(file);
    REQUIRE(r.errors.empty());
    REQUIRE(r.spec.nodes.size() == 2);
    const auto& inputs = r.spec.nodes[0].inputs;
    REQUIRE(inputs.size() == 3);
    CHECK(inputs[0].port == "log");
    std::map<std::string, const InputSpec*> by_port;
    for (const auto& in : inputs) by_port[in.port] = &in;
    REQUIRE(by_port.count("valence"));
    CHECK(by_port["valence"]->from_node == "face");
    CHECK(by_port["valence"]->from_port == "valence");
    CHECK(by_port["valence"]->loc.line == 7);
    REQUIRE(by_port.count("rupture"));
    CHECK(by_port["rupture"]->queue_size == 64);
  }
  SECTION("a wire for an unknown node, or of the wrong shape, is an error at its line") {
    auto file = tmp.write("top.toml", R"(include = ["shared.toml"]
[wire.ghost]
valence = "face/valence"

[wire.session]
valence = "no-slash"
)");
    auto r = load_pipeline(file);
    REQUIRE(r.errors.size() == 2);
    CHECK_DIAG(r.errors, "wire.ghost", "top.toml", 2, "no node \"ghost\"");
    CHECK_DIAG(r.errors, "wire.session.valence", "top.toml", 6, "expected \"node_id/port\"");
  }
}

TEST_CASE("plugin_paths of every file add up, in include order, each against its own file", "[config][loader]") {
  TempDir tmp;
  tmp.write("robots/robot.toml", "[pipeline]\nplugin_paths = [\"robot-plugins\"]\n");
  tmp.write("parts/base.toml", "[pipeline]\nplugin_paths = [\"../shared\", \"/opt/vita/plugins\"]\n");
  auto file = tmp.write("pipelines/main.toml", R"(include = ["../parts/base.toml", "../robots/robot.toml"]
[pipeline]
plugin_paths = ["mine", "../shared"]
)");
  auto r = load_pipeline(file, {"pipeline.plugin_paths=[\"extra\"]"});
  INFO(vita::test::dump(r.errors));
  REQUIRE(r.ok());
  const fs::path root = fs::weakly_canonical(tmp.path());
  // A directory named twice is searched once, at its first place.
  const std::vector<fs::path> expected = {root / "shared", "/opt/vita/plugins", root / "robots/robot-plugins",
                                          root / "pipelines/mine", fs::current_path() / "extra"};
  CHECK(r.spec.plugin_paths == expected);
}

TEST_CASE("records and models default to the working directory, files and --set may move them", "[config][loader]") {
  TempDir tmp;
  auto plain = tmp.write("plain.toml", "[[node]]\nid = \"a\"\nplugin = \"test.counter\"\n");
  auto r = load_pipeline(plain);
  REQUIRE(r.ok());
  CHECK(r.spec.records_dir == fs::current_path() / "records");
  CHECK(r.spec.models_dir == fs::current_path() / "models");

  tmp.write("parts/study.toml", "[pipeline]\nrecords = \"../lab/records\"\nmodels = \"/srv/models\"\n");
  auto moved = tmp.write("p/moved.toml", "include = [\"../parts/study.toml\"]\n[[node]]\nid = \"a\"\nplugin = \"t\"\n");
  auto m = load_pipeline(moved);
  INFO(vita::test::dump(m.errors));
  REQUIRE(m.ok());
  CHECK(m.spec.records_dir == fs::weakly_canonical(tmp.path()) / "lab/records");  // against its own file
  CHECK(m.spec.models_dir == fs::path("/srv/models"));

  auto set = load_pipeline(moved, {"pipeline.records=out/r", "pipeline.models=\"m\""});
  REQUIRE(set.ok());
  CHECK(set.spec.records_dir == fs::current_path() / "out/r");  // --set: against the working directory
  CHECK(set.spec.models_dir == fs::current_path() / "m");

  auto bad = load_pipeline(plain, {"pipeline.records=3", "pipeline.models=\"\""});
  INFO(vita::test::dump(bad.errors));
  REQUIRE(bad.errors.size() == 2);
  const auto* records = vita::test::with_key(bad.errors, "pipeline.records");
  REQUIRE(records);
  CHECK(records->loc.file == "--set pipeline.records=3");
  CHECK(records->message == "expected path, got 3");
  const auto* models = vita::test::with_key(bad.errors, "pipeline.models");
  REQUIRE(models);
  CHECK(models->message == "expected a directory, got \"\"");
}
