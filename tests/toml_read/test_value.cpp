// vita_toml_read's value helpers: the one "file:line:column: key: message" form every reader
// of VITA's TOML files refuses a value in, and the typed getters behind "expected X, got Y".
// Each reader's own use of them is tested with that reader (a wrong-typed key naming file,
// line and key): tests/moderation, tests/language (exercises), tests/simulation (personas),
// tests/session (studies), tests/config (pipelines).
#include <vita_toml_read/read.hpp>
#include <vita_toml_read/value.hpp>

#include "thrown.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <functional>

namespace tr = vita::toml_read;
using Catch::Contains;

namespace {

tr::ValueError value_error_of(const std::function<void()>& read) { return vita::test::thrown<tr::ValueError>(read); }

// One of each TOML type, each on a line of its own, its value starting at column 5.
const char* const kDoc =
    "s = \"text\"\n"
    "i = 42\n"
    "f = 2.5\n"
    "b = true\n"
    "a = [1, 2]\n"
    "t = { x = 1 }\n"
    "d = 2026-12-24\n"
    "h = 03:50:00\n"
    "w = 2026-12-24T03:50:00Z\n"
    "n = nan\n"
    "p = inf\n";

}  // namespace

TEST_CASE("a place is the file, the line and column a value starts at, and its key", "[toml_read]") {
  const auto doc = tr::parse_text("# a comment\n[rule]\n  weight = 0.5\n", "rules.toml");
  const toml::node* weight = doc["rule"]["weight"].node();
  REQUIRE(weight != nullptr);
  const tr::Place p = tr::place("rules.toml", weight, "rule.weight");
  CHECK(p.file == "rules.toml");
  CHECK(p.line == 3);
  CHECK(p.column == 12);
  CHECK(p.key == "rule.weight");
  CHECK(tr::message(p, "too heavy") == "rules.toml:3:12: rule.weight: too heavy");

  // The key as written, for a key that is not allowed (the value starts elsewhere).
  for (const auto& [written, value] : *doc["rule"].as_table()) {
    const tr::Place k = tr::place("rules.toml", written, "rule.weight");
    CHECK(k.line == 3);
    CHECK(k.column == 3);
  }

  // What is not known is left out: no node is the file as a whole, no key no key.
  CHECK(tr::message(tr::place("rules.toml", nullptr, "rule"), "missing") == "rules.toml: rule: missing");
  CHECK(tr::message(tr::place("rules.toml", weight, ""), "too heavy") == "rules.toml:3:12: too heavy");
  CHECK(tr::message(tr::Place{"rules.toml", 3, 0, "rule.weight"}, "x") == "rules.toml:3: rule.weight: x");
}

TEST_CASE("fail throws a ValueError whose what() is the message and whose parts are kept", "[toml_read]") {
  const auto doc = tr::parse_text("\n\nid = 7\n", "lab/x.toml");
  const auto e = value_error_of([&] { tr::fail("lab/x.toml", doc.get("id"), "id", "must be a string"); });
  CHECK(std::string(e.what()) == "lab/x.toml:3:6: id: must be a string");
  CHECK(e.place.file == "lab/x.toml");
  CHECK(e.place.line == 3);
  CHECK(e.place.column == 6);
  CHECK(e.place.key == "id");
  CHECK(e.text == "must be a string");
  // A ValueError is a runtime_error: a reader that lets it through still says it all.
  CHECK_THROWS_WITH(tr::fail(tr::Place{"y.toml", 2, 0, "k"}, "bad"), "y.toml:2: k: bad");
}

TEST_CASE("type_name names every TOML type as a user reads it", "[toml_read]") {
  const auto doc = tr::parse_text(kDoc, "all.toml");
  const std::vector<std::pair<const char*, const char*>> expected = {
      {"s", "a string"}, {"i", "an integer"}, {"f", "a number"}, {"b", "a boolean"},   {"a", "an array"},
      {"t", "a table"},  {"d", "a date"},     {"h", "a time"},   {"w", "a date-time"}, {"n", "a number"}};
  for (const auto& [key, name] : expected) {
    INFO(key);
    CHECK(tr::type_name(*doc.get(key)) == name);
  }
}

TEST_CASE("each typed getter gives the value of its type and refuses every other type at its line", "[toml_read]") {
  const auto doc = tr::parse_text(kDoc, "all.toml");
  auto line_of = [&](const char* key) { return static_cast<int>(doc.get(key)->source().begin.line); };

  CHECK(tr::expect_string("all.toml", *doc.get("s"), "s") == "text");
  CHECK(tr::expect_integer("all.toml", *doc.get("i"), "i") == 42);
  CHECK(tr::expect_number("all.toml", *doc.get("f"), "f") == 2.5);
  CHECK(tr::expect_number("all.toml", *doc.get("i"), "i") == 42.0);  // an integer is a number
  CHECK(tr::expect_boolean("all.toml", *doc.get("b"), "b") == true);
  CHECK(tr::expect_array("all.toml", *doc.get("a"), "a").size() == 2);
  CHECK(tr::expect_table("all.toml", *doc.get("t"), "t").contains("x"));

  struct Getter {
    const char* accepts;  // the keys of kDoc it takes
    const char* expected;
    std::function<void(const toml::node&, const std::string&)> get;
  };
  const std::vector<Getter> getters = {
      {"s", "a string", [](const toml::node& n, const std::string& k) { tr::expect_string("all.toml", n, k); }},
      {"i", "an integer", [](const toml::node& n, const std::string& k) { tr::expect_integer("all.toml", n, k); }},
      {"if", "a number", [](const toml::node& n, const std::string& k) { tr::expect_number("all.toml", n, k); }},
      {"b", "true or false", [](const toml::node& n, const std::string& k) { tr::expect_boolean("all.toml", n, k); }},
      {"a", "an array", [](const toml::node& n, const std::string& k) { tr::expect_array("all.toml", n, k); }},
      {"t", "a table", [](const toml::node& n, const std::string& k) { tr::expect_table("all.toml", n, k); }},
  };
  for (const auto& g : getters) {
    for (const char* key : {"s", "i", "f", "b", "a", "t", "d", "h", "w"}) {
      if (std::string_view(g.accepts).find(key) != std::string_view::npos) continue;
      INFO(g.expected << " from " << key);
      const toml::node& n = *doc.get(key);
      const auto e = value_error_of([&] { g.get(n, std::string("top.") + key); });
      CHECK(e.place.line == line_of(key));
      CHECK(e.place.column == 5);
      CHECK(e.place.key == std::string("top.") + key);
      CHECK(std::string(e.what()) == "all.toml:" + std::to_string(line_of(key)) + ":5: top." + key + ": expected " +
                                         g.expected + ", got " + std::string(tr::type_name(n)));
    }
  }
}

TEST_CASE("a number or integer out of its range names the range and the value", "[toml_read]") {
  const auto doc = tr::parse_text("w = 1.5\ng = 11\nz = 0\nneg = -3\nnan = nan\ninf = inf\nf = 2.0\n", "r.toml");
  auto what = [&](const std::function<void()>& read) { return std::string(value_error_of(read).what()); };
  CHECK(tr::expect_number("r.toml", *doc.get("w"), "w", 0, 2) == 1.5);
  CHECK(what([&] { tr::expect_number("r.toml", *doc.get("w"), "w", 0, 1); }) ==
        "r.toml:1:5: w: expected a number in [0, 1], got 1.5");
  CHECK(what([&] { tr::expect_number("r.toml", *doc.get("neg"), "neg", 0.5); }) ==
        "r.toml:4:7: neg: expected a number >= 0.5, got -3");
  CHECK(what([&] { tr::expect_number("r.toml", *doc.get("w"), "w", -std::numeric_limits<double>::infinity(), 1); }) ==
        "r.toml:1:5: w: expected a number <= 1, got 1.5");
  // NaN and infinity are in no range, not even an unbounded one.
  CHECK_THAT(what([&] { tr::expect_number("r.toml", *doc.get("nan"), "nan"); }),
             Contains("nan: expected a number, got") && Contains("nan"));
  CHECK(what([&] { tr::expect_number("r.toml", *doc.get("inf"), "inf"); }) ==
        "r.toml:6:7: inf: expected a number, got inf");
  CHECK_THAT(what([&] { tr::expect_number("r.toml", *doc.get("inf"), "inf", 0, 1e9); }),
             Contains("inf: expected a number in [0, 1e+09], got inf"));
  // A wrong type names the range it would have had to be in.
  CHECK(what([&] { tr::expect_number("r.toml", toml::value<std::string>("x"), "s", 0, 1); }) ==
        "r.toml: s: expected a number in [0, 1], got a string");

  CHECK(tr::expect_integer("r.toml", *doc.get("z"), "z", 0, 10) == 0);
  CHECK(what([&] { tr::expect_integer("r.toml", *doc.get("g"), "g", 0, 10); }) ==
        "r.toml:2:5: g: expected an integer in [0, 10], got 11");
  CHECK(what([&] { tr::expect_integer("r.toml", *doc.get("z"), "z", 1); }) ==
        "r.toml:3:5: z: expected an integer >= 1, got 0");
  CHECK(what([&] { tr::expect_integer("r.toml", *doc.get("f"), "f", 1); }) ==
        "r.toml:7:5: f: expected an integer >= 1, got a number");
}
