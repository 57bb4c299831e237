// Reading values out of a parsed TOML document, with one form for what a reader refuses:
// "file:line:column: key: message", such as
//   rules.toml:4:10: rule[0].weight: expected a number in [0, 1], got a string
// Every reader of VITA's TOML files (moderation rules, exercises, personas, studies; the
// pipeline loader for its positions) says where a value is through these, so that a user
// reads one form whichever file is wrong.
#pragma once

#include <toml++/toml.h>

#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>

namespace vita::toml_read {

// A value's place in a file, for messages.
struct Place {
  std::string file;
  int line = 0;     // 0: the file as a whole (a key missing from it)
  int column = 0;   // 0: the line as a whole
  std::string key;  // dotted, as the user writes it ("rule[3].pattern"); "" for none
};

// Where `node` starts; a null node is the file as a whole.
Place place(std::string_view file, const toml::node* node, std::string key);
// Where a region starts (a node's or a key's source()).
Place place(std::string_view file, const toml::source_region& region, std::string key = "");
// Where a key is written (not its value): for a key that is not allowed.
Place place(std::string_view file, const toml::key& written, std::string key);

// "file:line:column: key: text", leaving out the parts that are not known.
std::string message(const Place& at, std::string_view text);

// "a string", "an integer", "a number" (a float), "a boolean", "an array", "a table",
// "a date", "a time" or "a date-time": what a user wrote instead, in "got ..." texts.
std::string_view type_name(const toml::node& node);

// A value a reader refuses. what() is message(place, text); the parts are kept apart for
// readers that turn it into an error of their own (a ConfigError naming the key, say).
class ValueError : public std::runtime_error {
 public:
  ValueError(Place at, std::string text);

  Place place;
  std::string text;
};

[[noreturn]] void fail(Place at, std::string text);
[[noreturn]] void fail(std::string_view file, const toml::node* at, std::string key, std::string text);

// The value if it has the type, else a ValueError at it: "expected a table, got an array".
const toml::table& expect_table(std::string_view file, const toml::node& node, std::string_view key);
const toml::array& expect_array(std::string_view file, const toml::node& node, std::string_view key);
const std::string& expect_string(std::string_view file, const toml::node& node, std::string_view key);
bool expect_boolean(std::string_view file, const toml::node& node, std::string_view key);

// A number (an integer or a float) in [lo, hi], else a ValueError: "expected a number in
// [0, 1], got 1.5" or "..., got a string"; without an upper bound "expected a number >= 0".
// NaN and the infinities are in no range.
double expect_number(std::string_view file, const toml::node& node, std::string_view key,
                     double lo = -std::numeric_limits<double>::infinity(),
                     double hi = std::numeric_limits<double>::infinity());
// The same for an integer (a float, even 2.0, is not one).
std::int64_t expect_integer(std::string_view file, const toml::node& node, std::string_view key,
                            std::int64_t lo = std::numeric_limits<std::int64_t>::min(),
                            std::int64_t hi = std::numeric_limits<std::int64_t>::max());

}  // namespace vita::toml_read
