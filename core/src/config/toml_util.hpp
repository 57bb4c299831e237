// Helpers shared by the pipeline loader: TOML values as JSON, TOML positions as SourceLocs,
// and the format's limits on what a file may hold.
#pragma once

#include <vita/core/diagnostics.hpp>

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace vita::core::config {

// How deep tables and arrays may nest. TOML++ and every walk of the parsed values (to JSON,
// JSON's own dump and destruction, the nodes' parameter code) recurse once per level, and
// TOML++ bounds only inline values (256), so 15,000 levels of dotted keys overflowed the
// stack. Pipelines nest a few levels; an inline tree costs two per level.
constexpr std::size_t kMaxNesting = 100;

// A pipeline is written by hand (the largest shipped file is 12 KB). The bound keeps what
// TOML++ does in time and memory per file small: some of its checks are linear per key.
constexpr std::uintmax_t kMaxFileBytes = 1024 * 1024;

// Thrown by to_json for a value nested deeper than kMaxNesting, which find_too_deep keeps
// out of parsed files; values built otherwise are held to the same bound.
struct TooDeep : std::runtime_error {
  TooDeep();
};

// Integers stay int64, floats double, tables objects, arrays arrays; dates and times become
// their TOML text since JSON has no such type.
nlohmann::json to_json(const toml::node& node);

// `file` is passed explicitly because nodes built outside a parsed document (--set values)
// carry no path of their own.
SourceLoc loc_of(const toml::source_region& region, const std::string& file);

// The value as it would be shown back to the user in "got ..." texts.
std::string shown(const toml::node& node);

struct TextSpot {
  int line = 0;
  int column = 0;
};

// Where TOML text first opens a table or array deeper than `limit`, counting every part of a
// [header] or dotted key and every inline table or array; nullopt when it does not. It reads
// the text before TOML++ does, because TOML++ itself recurses through the parsed levels.
// Linear in the text; for text that is not valid TOML it gives some answer and TOML++
// reports the syntax.
std::optional<TextSpot> find_too_deep(std::string_view text, std::size_t limit = kMaxNesting);

// The message for either of the above.
std::string too_deep_message();

}  // namespace vita::core::config
