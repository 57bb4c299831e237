// The pipeline format's limits: nesting depth, include depth, file size and the ranges of
// the numbers that become periods, deadlines and queue sizes. Each is refused with an error
// naming the file, the line and the limit, never by a crash.
#include "config_helpers.hpp"

#include <vita/core/pipeline_loader.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/core/validator.hpp>

#include <catch2/catch.hpp>

using vita::core::load_pipeline;
using vita::test::TempDir;
namespace fs = std::filesystem;

namespace {

std::string repeated(const std::string& part, std::size_t n, const std::string& sep) {
  std::string out;
  for (std::size_t i = 0; i < n; ++i) out += (i ? sep : "") + part;
  return out;
}

// The one error whose message has `text`, for limits reported without a key.
const vita::core::Diagnostic* with_text(const vita::core::Diagnostics& errors, const std::string& text) {
  for (const auto& e : errors)
    if (e.message.find(text) != std::string::npos) return &e;
  return nullptr;
}

void check_too_deep(const vita::core::LoadResult& r, const std::string& file, int line) {
  INFO(vita::test::dump(r.errors));
  const auto* d = with_text(r.errors, "nested more than 100 deep");
  REQUIRE(d != nullptr);
  CHECK(vita::test::ends_with(d->loc.file, file));
  CHECK(d->loc.line == line);
  CHECK(d->str().find(file + ":" + std::to_string(line) + ":") != std::string::npos);
}

}  // namespace

TEST_CASE("15,000 levels of dotted keys are refused at the nesting limit, not by a crash", "[config][limits]") {
  TempDir tmp;
  auto r =
      load_pipeline(tmp.write("dotted.toml", "[blackboard]\nname = \"deep\"\n" + repeated("a", 15000, ".") + " = 1\n"));
  check_too_deep(r, "dotted.toml", 3);
}

TEST_CASE("15,000 levels of [a.a.a] headers are refused at the nesting limit", "[config][limits]") {
  TempDir tmp;
  auto r = load_pipeline(tmp.write("headers.toml", "# deep\n[blackboard." + repeated("a", 15000, ".") + "]\nx = 1\n"));
  check_too_deep(r, "headers.toml", 2);
  // An array of tables counts its array too, quoted keys count like bare ones and a dot
  // inside quotes is part of one key.
  auto aot = load_pipeline(tmp.write("aot.toml", "[[" + repeated("\"q.q\"", 15000, " . ") + "]]\n"));
  check_too_deep(aot, "aot.toml", 1);
}

TEST_CASE("nesting adds up across a header, a dotted key and inline values", "[config][limits]") {
  TempDir tmp;
  // 40 header levels + 40 dotted parts + 25 inline levels: each part alone is well below.
  const std::string header = "[" + repeated("h", 40, ".") + "]\n";
  const std::string key = repeated("k", 40, ".");
  auto r = load_pipeline(
      tmp.write("sum.toml", header + key + " = " + repeated("{ x = ", 25, "") + "1" + repeated(" }", 25, "") + "\n"));
  check_too_deep(r, "sum.toml", 2);
  // Arrays nested inside a multi-line array, past TOML++'s own limit of 256.
  auto arrays = load_pipeline(tmp.write(
      "arrays.toml", "[blackboard]\nv = [\n" + repeated("[", 300, "\n") + "1" + repeated("]", 300, "") + "\n]\n"));
  check_too_deep(arrays, "arrays.toml", 101);  // line n opens level n
}

TEST_CASE("nesting up to the limit loads, and dots in strings and values are not levels", "[config][limits]") {
  TempDir tmp;
  // [blackboard] is level 1; 99 more dotted tables reach 100, the value 1 lies inside them.
  auto r = load_pipeline(tmp.write(
      "edge.toml", "[blackboard]\n" + repeated("b", 100, ".") + " = 1\n" + "s = \"" + repeated("x", 500, ".") + "\"\n" +
                       "m = '''\n" + repeated("[{", 300, "") + "'''\n" + "f = [" + repeated("1.5", 500, ", ") + "]\n" +
                       "# [" + repeated("c", 500, ".") + "]\n" + "t = \"\"\"x \\\"\"\" " + repeated("[{.", 200, "") +
                       "\"\"\"\"\n" + "u = 'C:\\dir\\' \n" + "d = 1979-05-27 07:32:00Z\n" +
                       "i = { a.b.c = [1, { d = 2 }], \"e.f\" = [] }\n"));
  if (r.ok()) {
    CHECK(r.spec.blackboard["t"] == "x \"\"\" " + repeated("[{.", 200, "") + "\"");
    CHECK(r.spec.blackboard["i"]["a"]["b"]["c"][1]["d"] == 2);
  }
  INFO(vita::test::dump(r.errors));
  CHECK(r.ok());
  auto over = load_pipeline(tmp.write("over.toml", "[blackboard]\n" + repeated("b", 101, ".") + " = 1\n"));
  check_too_deep(over, "over.toml", 2);
}

TEST_CASE("a --set value nested too deep is refused naming the override", "[config][limits]") {
  TempDir tmp;
  auto file = tmp.write("set.toml", "[blackboard]\nx = 1\n");
  const std::string value = repeated("{ a = ", 150, "") + "1" + repeated(" }", 150, "");
  auto r = load_pipeline(file, {"blackboard.deep=" + value});
  INFO(vita::test::dump(r.errors));
  const auto* d = with_text(r.errors, "nested more than 100 deep");
  REQUIRE(d != nullptr);
  CHECK(d->loc.file.rfind("--set blackboard.deep=", 0) == 0);
}

TEST_CASE("includes nested more than 32 deep are refused at the include line", "[config][limits]") {
  TempDir tmp;
  for (int i = 0; i < 40; ++i)
    tmp.write("f" + std::to_string(i) + ".toml",
              "# file " + std::to_string(i) + "\ninclude = [\"f" + std::to_string(i + 1) + ".toml\"]\n");
  tmp.write("f40.toml", "[[node]]\nid = \"a\"\nplugin = \"test.counter\"\n");
  auto r = load_pipeline(tmp / "f0.toml");
  INFO(vita::test::dump(r.errors));
  const auto* d = with_text(r.errors, "includes nested more than 32 deep");
  REQUIRE(d != nullptr);
  CHECK(vita::test::ends_with(d->loc.file, "f32.toml"));
  CHECK(d->loc.line == 2);
  CHECK(d->key == "include[0]");
  // 32 includes in a chain are fine.
  auto ok = load_pipeline(tmp / "f9.toml");
  INFO(vita::test::dump(ok.errors));
  CHECK(ok.ok());
}

TEST_CASE("a pipeline file over 1 MiB is refused before it is parsed", "[config][limits]") {
  TempDir tmp;
  const std::string line = "# " + std::string(1022, 'x') + "\n";
  std::string big = "[[node]]\nid = \"a\"\nplugin = \"test.counter\"\n";
  while (big.size() <= 1024 * 1024) big += line;
  auto r = load_pipeline(tmp.write("big.toml", big));
  INFO(vita::test::dump(r.errors));
  const auto* d = with_text(r.errors, "a pipeline file may be at most 1048576 bytes");
  REQUIRE(d != nullptr);
  CHECK(vita::test::ends_with(d->loc.file, "big.toml"));
  CHECK(d->message.find(std::to_string(big.size()) + " bytes") != std::string::npos);
  // Included files are held to the same limit.
  auto inc = load_pipeline(tmp.write("inc.toml", "\ninclude = [\"big.toml\"]\n"));
  const auto* di = with_text(inc.errors, "a pipeline file may be at most");
  REQUIRE(di != nullptr);
  CHECK(vita::test::ends_with(di->loc.file, "big.toml"));
}

TEST_CASE("tick_hz is a rate the tree runner can keep: 0.1 to 10000", "[config][limits]") {
  TempDir tmp;
  for (const char* bad : {"2e9", "1e-300", "10000.5", "0.05", "1e400"}) {
    INFO(bad);
    auto r = load_pipeline(tmp.write("hz.toml", std::string("[pipeline]\nname = \"hz\"\ntick_hz = ") + bad + "\n"));
    if (std::string(bad) == "1e400") {  // not a TOML number: TOML++ refuses it itself
      CHECK_FALSE(r.ok());
      continue;
    }
    CHECK_DIAG(r.errors, "pipeline.tick_hz", "hz.toml", 3, "expected number in [0.1, 10000], got ");
  }
  for (const char* good : {"0.1", "10000", "1000", "2.5"}) {
    INFO(good);
    auto r = load_pipeline(tmp.write("hz.toml", std::string("[pipeline]\ntick_hz = ") + good + "\n"));
    INFO(vita::test::dump(r.errors));
    CHECK(r.ok());
    CHECK(r.spec.tick_hz == std::stod(good));
  }
  auto set = load_pipeline(tmp.write("hz.toml", "[pipeline]\ntick_hz = 10\n"), {"pipeline.tick_hz=1e12"});
  INFO(vita::test::dump(set.errors));
  const auto* d = vita::test::with_key(set.errors, "pipeline.tick_hz");
  REQUIRE(d != nullptr);
  CHECK(d->loc.file == "--set pipeline.tick_hz=1e12");
  CHECK(d->message.find("expected number in [0.1, 10000], got 1000000000000") != std::string::npos);
}

TEST_CASE("stop_deadline_ms and queue sizes have ranges", "[config][limits]") {
  TempDir tmp;
  auto file = [&](const std::string& name, const std::string& deadline, const std::string& queue) {
    return tmp.write(name, "[pipeline]\nstop_deadline_ms = " + deadline +
                               "\n\n[[node]]\nid = \"a\"\nplugin = \"test.counter\"\n\n[[node]]\nid = \"b\"\n"
                               "plugin = \"test.sink\"\ninputs = { in = { from = \"a/out\", queue = " +
                               queue + " } }\n");
  };
  auto r = load_pipeline(file("ranges.toml", "9000000000000", "1000001"));
  CHECK_DIAG(r.errors, "pipeline.stop_deadline_ms", "ranges.toml", 2,
             "expected integer in [0, 600000], got 9000000000000");
  CHECK_DIAG(r.errors, "node[b].inputs.in.queue", "ranges.toml", 11, "expected integer in [1, 1000000], got 1000001");
  auto ok = load_pipeline(file("ok.toml", "600000", "1000000"));
  INFO(vita::test::dump(ok.errors));
  CHECK(ok.ok());
}

TEST_CASE("a pipeline with no nodes and no tree is refused by validation, naming the file", "[config][limits]") {
  TempDir tmp;
  // What is left of a pipeline whose include line was cut off.
  auto file = tmp.write("cut.toml", "[pipeline]\nname = \"cut\"\n");
  auto loaded = load_pipeline(file);
  REQUIRE(loaded.ok());
  vita::core::PluginRegistry registry;
  auto v = vita::core::validate(loaded.spec, registry);
  INFO(vita::test::dump(v.errors));
  REQUIRE(v.errors.size() == 1);
  CHECK(vita::test::ends_with(v.errors[0].loc.file, "cut.toml"));
  CHECK(v.errors[0].message.find("no [[node]] and no [tree]") != std::string::npos);
  CHECK(v.errors[0].str().find("cut.toml: error:") != std::string::npos);

  // A tree alone is a pipeline; so are nodes alone (see the other validator tests).
  auto tree_only = load_pipeline(tmp.write("tree.toml", R"([tree]
root = "hello"
[tree.nodes.hello]
type = "Log"
text = "hi"
)"));
  REQUIRE(tree_only.ok());
  auto vt = vita::core::validate(tree_only.spec, registry);
  INFO(vita::test::dump(vt.errors));
  CHECK(vt.ok());
}
