// Reading a TOML file within the limits that every TOML file VITA reads is held to (its size
// and how deep its tables and arrays nest), with TOML++'s errors turned into one error type
// that says "file:line:column: message". Core and plugins both read TOML and neither may
// depend on the other, so this library sits below both; it needs TOML++ and nothing of VITA.
#pragma once

#include <toml++/toml.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace vita::toml_read {

// How deep tables and arrays may nest. TOML++ and every walk of the parsed values (to JSON,
// JSON's own dump and destruction, a reader's own code) recurse once per level, and TOML++
// bounds only inline values (256), so 15,000 levels of dotted keys overflowed the stack.
// VITA's files nest a few levels; an inline tree costs two per level.
constexpr std::size_t kMaxNesting = 100;

// Every file is written by hand (the largest shipped one is 12 KB). The bound keeps what
// TOML++ does in time and memory per file small: some of its checks are linear per key.
constexpr std::uintmax_t kMaxFileBytes = 1024 * 1024;

// "file:line:column", "file:line" without a column, "file" without a line (0 is none).
std::string where(std::string_view file, int line, int column = 0);
// The start of `region`, line and column.
std::string where(std::string_view file, const toml::source_region& region);

// Why a file could not be read as TOML. what() is "file:line:column: message" (see where);
// the parts are kept apart for readers that report them in their own form.
class Error : public std::runtime_error {
 public:
  enum class Kind {
    unreadable,  // missing, a directory, or a read error
    too_large,   // more than kMaxFileBytes
    too_deep,    // nested more than kMaxNesting (line and column of the first level too many)
    syntax,      // TOML++ refused it
  };
  Error(Kind kind, std::string file, int line, int column, std::string message);

  Kind kind;
  std::string file;
  int line = 0;
  int column = 0;
  std::string message;
};

// Thrown by a walk of values that were not parsed by this library (built in code, say) when
// they nest deeper than kMaxNesting; find_too_deep keeps parsed ones within it.
struct TooDeep : std::runtime_error {
  TooDeep();
};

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

// The messages of Error::Kind::too_deep and too_large. `what` names the kind of file, as in
// "a pipeline file may be at most ...".
std::string too_deep_message();
std::string too_large_message(std::uintmax_t size, std::string_view what = "TOML file");

// `text` parsed, after checking its size and nesting; `name` is the file it came from, for
// errors and for TOML++'s source regions. Throws Error.
toml::table parse_text(std::string_view text, std::string_view name);

// The file read (never more than kMaxFileBytes + 1 bytes of it, so a device or a growing file
// cannot exhaust memory) and parsed as parse_text does. `what` names the kind of file in
// the messages ("cannot read rules file: no such file"). Throws Error.
toml::table parse_file(const std::filesystem::path& path, std::string_view what = "TOML file");

}  // namespace vita::toml_read
