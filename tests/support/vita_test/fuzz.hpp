// A seeded mutation loop's parts, for the fuzz tests of parsers: byte mutations, inputs
// kept as regression files, and running one input in a child process so that a crash or a
// hang is a result to report instead of the end of the test program.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace vita::test::fuzz {

using Rng = std::mt19937_64;

// VITA_FUZZ_SEED when set (to replay a run), else `fallback`: the same inputs every run.
std::uint64_t seed(std::uint64_t fallback);
// VITA_FUZZ_ITERATIONS when set, else `fallback`.
std::size_t iterations(std::size_t fallback);

// One random change: flip a bit, insert, delete or overwrite bytes, splice in a span of
// `donor`, duplicate a span, or truncate. Interesting bytes (brackets, quotes, dots, '=',
// newlines, 0xff, NUL) are inserted more often than chance would.
void mutate(std::string& bytes, Rng& rng, const std::string& donor = {});

// `count` (1 to 4 by default) mutations in a row.
void mutate_some(std::string& bytes, Rng& rng, const std::string& donor = {}, int count = 0);

// A uniform integer in [lo, hi].
std::size_t pick(Rng& rng, std::size_t lo, std::size_t hi);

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
std::filesystem::path keep(const std::filesystem::path& dir, const std::string& prefix, const std::string& bytes,
                           const std::string& ext);

// Every regular file in `dir` whose name starts with `prefix`, sorted; none if no dir.
std::vector<std::filesystem::path> kept(const std::filesystem::path& dir, const std::string& prefix);

std::string read_file(const std::filesystem::path& file);
void write_file(const std::filesystem::path& file, const std::string& bytes);

}  // namespace vita::test::fuzz
