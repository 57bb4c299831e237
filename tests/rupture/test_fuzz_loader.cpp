// The loader on mutated files: every input is read or refused with a DataError naming the
// file; none crashes, hangs or throws anything else, and what is read resamples and windows.
#include "rupture_support.hpp"

#include <vita_rupture/windows.hpp>
#include <vita_test/fuzz.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

namespace r = vita::rupture;
namespace fuzz = vita::test::fuzz;

TEST_CASE("rupture data: mutated files are read or refused with a DataError, never anything else") {
  using vita::test::rupture::header_line;
  using vita::test::rupture::row;
  std::string valid = header_line();
  for (int t = 0; t < 14; ++t) valid += row("P3", std::to_string(t * 0.8), t, 0.1 * t, t % 5 == 0 ? 1 : 0, t % 4 != 1);
  vita::test::TempDir dir;
  const auto file = dir / "fuzz.csv";
  fuzz::Rng rng(fuzz::seed(18));
  const std::size_t n = fuzz::iterations(3000);
  std::size_t read = 0, refused = 0;
  for (std::size_t i = 0; i < n; ++i) {
    std::string input = valid;
    fuzz::mutate_some(input, rng, valid);
    dir.write("fuzz.csv", input);
    try {
      const auto rec = r::load_recording(file);
      const auto windows = r::make_windows(r::resample(rec), r::WindowOptions{4, 1, 1});
      for (const auto& w : windows) REQUIRE(w.audio.allFinite());
      ++read;
    } catch (const r::DataError& e) {
      REQUIRE(std::string(e.what()).rfind(file.string() + ":", 0) == 0);
      ++refused;
    } catch (const std::exception& e) {
      FAIL("input " << fuzz::keep(dir.path(), "rupture", input, ".csv") << ": " << e.what());
    }
  }
  INFO(read << " read, " << refused << " refused");
  CHECK(read + refused == n);
  CHECK(read > 0);
  CHECK(refused > 0);
}
