// Seeded mutation fuzzing for decoders in the test suite: byte mutations of valid inputs,
// a seed that is printed (and can be given back), and inputs that ever crashed kept as
// regression files that are replayed before the loop.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <random>
#include <span>
#include <string>
#include <vector>

namespace vita::test::fuzz {

using Bytes = std::vector<std::uint8_t>;

// One random change to `bytes`: a bit flip, an interesting byte (0x00, 0xff, 0x7f, ...), an
// insertion, a deletion, a duplicated range, a splice with `donor` (another valid input), or
// a truncation. Never leaves `bytes` longer than `max_size`.
void mutate(Bytes& bytes, std::mt19937_64& rng, std::span<const std::uint8_t> donor = {},
            std::size_t max_size = 1 << 16);

// The seed from VITA_FUZZ_SEED, else a fresh one; printed either way so a failure can be
// replayed with the same inputs.
std::uint64_t seed(const char* what);

// How long a loop may run: VITA_FUZZ_SECONDS, else `fallback`.
std::chrono::seconds budget(std::chrono::seconds fallback);

// The regression inputs in `dir` (crash-*.bin), in name order.
std::vector<Bytes> regressions(const std::filesystem::path& dir);

// While one exists, an input that kills the process (a signal, or a sanitizer's report) is
// written to `dir`/crash-<hash>.bin first, to be committed as a regression. set() names
// the input about to be tried (kept by reference: it must stay alive until the next set()).
class CrashKeeper {
 public:
  explicit CrashKeeper(const std::filesystem::path& dir);
  ~CrashKeeper();
  CrashKeeper(const CrashKeeper&) = delete;
  CrashKeeper& operator=(const CrashKeeper&) = delete;
  void set(const Bytes& input);
  // Writes `input` as a regression file now (for a failure that is not a crash) and returns
  // its path.
  std::filesystem::path keep(const Bytes& input) const;

 private:
  std::filesystem::path dir_;
};

}  // namespace vita::test::fuzz
