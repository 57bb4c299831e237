#include <vita_toml_read/read.hpp>
#include <vita_toml_read/value.hpp>

#include <cmath>
#include <sstream>

namespace vita::toml_read {

namespace {

template <typename T>
std::string text_of(T v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

// "a number in [0, 1]", "an integer >= 1", "a number": the bounds that are bounds.
template <typename T>
std::string wanted(std::string_view what, T lo, T hi) {
  const bool has_lo = lo > std::numeric_limits<T>::lowest();
  const bool has_hi = hi < std::numeric_limits<T>::max();
  std::string out(what);
  if (has_lo && has_hi) out += " in [" + text_of(lo) + ", " + text_of(hi) + "]";
  else if (has_lo) out += " >= " + text_of(lo);
  else if (has_hi) out += " <= " + text_of(hi);
  return out;
}

[[noreturn]] void wrong_type(std::string_view file, const toml::node& node, std::string_view key,
                             std::string_view expected) {
  fail(place(file, &node, std::string(key)),
       "expected " + std::string(expected) + ", got " + std::string(type_name(node)));
}

}  // namespace

Place place(std::string_view file, const toml::source_region& region, std::string key) {
  return Place{std::string(file), static_cast<int>(region.begin.line), static_cast<int>(region.begin.column),
               std::move(key)};
}

Place place(std::string_view file, const toml::node* node, std::string key) {
  if (!node) return Place{std::string(file), 0, 0, std::move(key)};
  return place(file, node->source(), std::move(key));
}

Place place(std::string_view file, const toml::key& written, std::string key) {
  return place(file, written.source(), std::move(key));
}

std::string message(const Place& at, std::string_view text) {
  std::string out = where(at.file, at.line, at.column) + ": ";
  if (!at.key.empty()) out += at.key + ": ";
  out += text;
  return out;
}

std::string_view type_name(const toml::node& node) {
  switch (node.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a number";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    case toml::node_type::date: return "a date";
    case toml::node_type::time: return "a time";
    case toml::node_type::date_time: return "a date-time";
    case toml::node_type::none: break;
  }
  return "nothing";
}

ValueError::ValueError(Place at, std::string t)
    : std::runtime_error(message(at, t)), place(std::move(at)), text(std::move(t)) {}

void fail(Place at, std::string text) { throw ValueError(std::move(at), std::move(text)); }

void fail(std::string_view file, const toml::node* at, std::string key, std::string text) {
  fail(place(file, at, std::move(key)), std::move(text));
}

const toml::table& expect_table(std::string_view file, const toml::node& node, std::string_view key) {
  if (const auto* t = node.as_table()) return *t;
  wrong_type(file, node, key, "a table");
}

const toml::array& expect_array(std::string_view file, const toml::node& node, std::string_view key) {
  if (const auto* a = node.as_array()) return *a;
  wrong_type(file, node, key, "an array");
}

const std::string& expect_string(std::string_view file, const toml::node& node, std::string_view key) {
  if (const auto* s = node.as_string()) return s->get();
  wrong_type(file, node, key, "a string");
}

bool expect_boolean(std::string_view file, const toml::node& node, std::string_view key) {
  if (const auto* b = node.as_boolean()) return b->get();
  wrong_type(file, node, key, "true or false");
}

double expect_number(std::string_view file, const toml::node& node, std::string_view key, double lo, double hi) {
  const std::string expected = wanted("a number", lo, hi);
  if (!node.is_number()) wrong_type(file, node, key, expected);
  const double v = *node.value<double>();
  // Written so that NaN, which compares false with everything, is out of every range.
  if (!(std::isfinite(v) && v >= lo && v <= hi))
    fail(place(file, &node, std::string(key)), "expected " + expected + ", got " + text_of(v));
  return v;
}

std::int64_t expect_integer(std::string_view file, const toml::node& node, std::string_view key, std::int64_t lo,
                            std::int64_t hi) {
  const std::string expected = wanted("an integer", lo, hi);
  const auto* i = node.as_integer();
  if (!i) wrong_type(file, node, key, expected);
  const std::int64_t v = i->get();
  if (v < lo || v > hi) fail(place(file, &node, std::string(key)), "expected " + expected + ", got " + text_of(v));
  return v;
}

}  // namespace vita::toml_read
