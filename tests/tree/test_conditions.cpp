#include "tree_support.hpp"

using namespace vita;
using namespace vita::test;

namespace {

Status condition(const json& blackboard, const std::string& key, const std::string& op,
                 std::optional<json> value = std::nullopt) {
  json args = {{"key", key}, {"op", op}};
  if (value) args["value"] = *value;
  SpecBuilder b;
  b.node("main", "Condition", args);
  Harness h(b.spec, {}, blackboard);
  return h.tick();
}

constexpr Status S = Status::success;
constexpr Status F = Status::failure;

}  // namespace

TEST_CASE("Condition compares numbers numerically") {
  const json bb = {{"n", 3}, {"x", 2.5}};
  CHECK(condition(bb, "n", "==", 3) == S);
  CHECK(condition(bb, "n", "==", 3.0) == S);
  CHECK(condition(bb, "n", "==", 4) == F);
  CHECK(condition(bb, "n", "!=", 4) == S);
  CHECK(condition(bb, "n", "!=", 3) == F);
  CHECK(condition(bb, "n", "<", 4) == S);
  CHECK(condition(bb, "n", "<", 3) == F);
  CHECK(condition(bb, "n", "<=", 3) == S);
  CHECK(condition(bb, "n", ">", 3) == F);
  CHECK(condition(bb, "n", ">", 2.9) == S);
  CHECK(condition(bb, "n", ">=", 3) == S);
  CHECK(condition(bb, "x", "<", 3) == S);
  CHECK(condition(bb, "x", ">=", 2.6) == F);
}

TEST_CASE("Condition on strings and mixed types") {
  const json bb = {{"s", "abc"}, {"n", 3}, {"list", {1, 2}}};
  CHECK(condition(bb, "s", "==", "abc") == S);
  CHECK(condition(bb, "s", "<", "abd") == S);
  CHECK(condition(bb, "s", ">", "abd") == F);
  CHECK(condition(bb, "n", "==", "3") == F);
  CHECK(condition(bb, "n", "!=", "3") == S);
  CHECK(condition(bb, "n", "<", "4") == F);  // no order between a number and a string
  CHECK(condition(bb, "list", "==", json{1, 2}) == S);
}

TEST_CASE("Condition on a missing key is false for comparisons, not an error") {
  const json bb = {{"z", nullptr}};
  for (const char* op : {"==", "!=", "<", "<=", ">", ">="}) {
    INFO(op);
    CHECK(condition(bb, "nope", op, 1) == F);
  }
  CHECK(condition(bb, "nope", "missing") == S);
  CHECK(condition(bb, "nope", "exists") == F);
  CHECK(condition(bb, "z", "exists") == S);
  CHECK(condition(bb, "z", "missing") == F);
}

TEST_CASE("Condition truthy") {
  const json bb = {{"zero", 0},   {"one", 1},        {"empty", ""},           {"text", "x"}, {"no", false},
                   {"yes", true}, {"none", nullptr}, {"list", json::array()}, {"full", {1}}, {"half", 0.5}};
  CHECK(condition(bb, "zero", "truthy") == F);
  CHECK(condition(bb, "one", "truthy") == S);
  CHECK(condition(bb, "half", "truthy") == S);
  CHECK(condition(bb, "empty", "truthy") == F);
  CHECK(condition(bb, "text", "truthy") == S);
  CHECK(condition(bb, "no", "truthy") == F);
  CHECK(condition(bb, "yes", "truthy") == S);
  CHECK(condition(bb, "none", "truthy") == F);
  CHECK(condition(bb, "list", "truthy") == F);
  CHECK(condition(bb, "full", "truthy") == S);
  CHECK(condition(bb, "missing", "truthy") == F);
}

TEST_CASE("Condition value may name another blackboard key") {
  const json bb = {{"score", 7}, {"limit", 5}};
  CHECK(condition(bb, "score", ">", "{limit}") == S);
  CHECK(condition(bb, "score", "<", "{limit}") == F);
  CHECK(condition(bb, "score", "<", "{unset}") == F);
}

TEST_CASE("Condition reads dotted keys inside stored values") {
  const json bb = {{"answer", {{"body", {{"words", 12}, {"final", true}}}}}};
  CHECK(condition(bb, "answer.body.words", ">", 10) == S);
  CHECK(condition(bb, "answer.body.words", "<", 10) == F);
  CHECK(condition(bb, "answer.body.final", "truthy") == S);
  CHECK(condition(bb, "answer.body.missing", "missing") == S);
}
