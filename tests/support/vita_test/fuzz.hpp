// A seeded mutation loop's parts, for the fuzz tests of parsers and decoders: byte mutations,
// a seed that is the same every run unless one is given back, inputs kept as regression
// files, and two ways to survive a crash long enough to report it: running one input in a
// child process (slow, but a hang is caught too), or a fatal-signal handler that writes the
// input being tried before the process dies (fast enough for a million inputs).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <random>
#include <span>
#include <string>
#include <vector>

namespace vita::test::fuzz {

using Rng = std::mt19937_64;
using Bytes = std::vector<std::uint8_t>;

// VITA_FUZZ_SEED when set (to replay a run), else `fallback`: the same inputs every run.
std::uint64_t seed(std::uint64_t fallback);
// VITA_FUZZ_ITERATIONS when set, else `fallback`.
std::size_t iterations(std::size_t fallback);

// A uniform integer in [lo, hi].
std::size_t pick(Rng& rng, std::size_t lo, std::size_t hi);

// One random change: flip a bit, insert, delete or overwrite bytes, splice in a span of
// `donor` (of the input itself without one), duplicate a span, or truncate. Bytes that
// change structure (brackets, quotes, '=', newlines; MessagePack's nil and 32-bit length
// forms; 0x00, 0xff) are written more often than chance would.
void mutate(std::string& bytes, Rng& rng, const std::string& donor = {});
// The same on binary input, never leaving it longer than `max_size`.
void mutate(Bytes& bytes, Rng& rng, std::span<const std::uint8_t> donor = {}, std::size_t max_size = 1 << 16);

// `count` (1 to 4 by default) mutations in a row.
void mutate_some(std::string& bytes, Rng& rng, const std::string& donor = {}, int count = 0);

struct Outcome {
  enum class Kind { passed, failed, crashed, hung };
  Kind kind = Kind::passed;
  int code = 0;        // exit code (failed) or signal number (crashed)
  std::string detail;  // what the child wrote to its report
  bool ok() const { return kind == Kind::passed; }
  std::string describe() const;
};

// Runs `check` in a forked child: it returns 0 when the property held, else non-zero after
// writing why to the report it is given. A child killed by a signal crashed; one still
// running after `timeout_s` (generous: it is a hang detector, not a time limit) hung and is
// killed. The caller must have no other threads running (fork copies only this one).
Outcome run_isolated(const std::function<int(std::string& report)>& check, unsigned timeout_s = 60);

// Writes `bytes` to `dir`/<prefix>-<hash of bytes><ext> (the same input, the same name) and
// returns the path.
std::filesystem::path keep(const std::filesystem::path& dir, const std::string& prefix, std::string_view bytes,
                           const std::string& ext);
std::filesystem::path keep(const std::filesystem::path& dir, const std::string& prefix, const Bytes& bytes,
                           const std::string& ext);

// Every regular file in `dir` whose name starts with `prefix`, sorted; none if no dir.
std::vector<std::filesystem::path> kept(const std::filesystem::path& dir, const std::string& prefix);

// TOML that nests `levels` deep in one of the ways that overflowed the stack of TOML++ or of
// a walk of its values (issue 15): `a.a.a... = 1`, `[a.a.a...]`, or `v = [[[...1...]]]`.
// Each is one line, the first of the text.
enum class Nesting { dotted_keys, headers, inline_arrays };
std::string deeply_nested_toml(Nesting how, std::size_t levels);
inline constexpr Nesting kEveryNesting[] = {Nesting::dotted_keys, Nesting::headers, Nesting::inline_arrays};
const char* name_of(Nesting how);

// Valid TOML, comment lines only, of at least `bytes` bytes.
std::string padded_toml(std::size_t bytes);

std::string read_file(const std::filesystem::path& file);
Bytes read_bytes(const std::filesystem::path& file);
void write_file(const std::filesystem::path& file, std::string_view bytes);

// While one exists, an input that kills the process (a signal, or a sanitizer's report) is
// written to `dir`/crash-<hash>.bin first, the name keep() gives it, to be committed as a
// regression. set() names the input about to be tried (kept by reference: it must stay alive
// until the next set()).
class CrashKeeper {
 public:
  explicit CrashKeeper(const std::filesystem::path& dir);
  ~CrashKeeper();
  CrashKeeper(const CrashKeeper&) = delete;
  CrashKeeper& operator=(const CrashKeeper&) = delete;
  void set(const Bytes& input);
  // Writes `input` as a regression file now (for a failure that is not a crash).
  std::filesystem::path keep(const Bytes& input) const;

 private:
  std::filesystem::path dir_;
};

}  // namespace vita::test::fuzz
