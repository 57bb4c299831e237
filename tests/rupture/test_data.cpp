// The rupture CSV format: the header, the loader's refusals with file, line and column, a
// missing modality, and writing then reading back.
#include "rupture_support.hpp"

#include <vita_face_action/action_units.hpp>
#include <vita_rupture/data.hpp>
#include <vita_speech/egemaps.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <string>

namespace r = vita::rupture;
using vita::test::TempDir;
using vita::test::rupture::header_line;
using vita::test::rupture::row;

namespace {

// Replaces the n-th comma-separated cell (0-based) of `line`.
std::string with_cell(std::string line, std::size_t cell, const std::string& value) {
  std::size_t start = 0;
  for (std::size_t i = 0; i < cell; ++i) start = line.find(',', start) + 1;
  std::size_t end = line.find_first_of(",\n", start);
  return line.replace(start, end - start, value);
}

// The error reading `text` as a file, which must name that file.
r::DataError error_of(const TempDir& dir, const std::string& text) {
  const auto file = dir.write("bad.csv", text);
  try {
    r::load_recording(file);
  } catch (const r::DataError& e) {
    CHECK(e.file() == file.string());
    CHECK(std::string(e.what()).rfind(file.string() + ":", 0) == 0);
    return e;
  }
  FAIL("no DataError for:\n" << text.substr(0, 300));
  return r::DataError("", 0, 0, "", "");
}

}  // namespace

TEST_CASE("rupture data: the header is subject, time_s, the project's 25 + 35 feature names, label") {
  const auto& header = r::csv_header();
  REQUIRE(header.size() == 2 + 25 + 35 + 1);
  CHECK(header.front() == "subject");
  CHECK(header[1] == "time_s");
  CHECK(header.back() == "label");
  for (std::size_t j = 0; j < 25; ++j) CHECK(header[2 + j] == vita::speech::lld_names()[j]);
  for (std::size_t j = 0; j < 35; ++j) CHECK(header[27 + j] == vita::face_action::feature_names()[j]);
  CHECK(header[2] == "Loudness_sma3");
  CHECK(header[27] == "AU01_r");
  CHECK(header[61] == "AU45_c");
}

TEST_CASE("rupture data: a file is read row by row, columns by name in any order, spaces trimmed") {
  TempDir dir;
  // Swap the first two feature columns in the header and in every row: names decide.
  auto swap = [](std::string line) {
    auto a = line.find(','), b = line.find(',', a + 1), c = line.find(',', b + 1), d = line.find(',', c + 1);
    const std::string f1 = line.substr(b + 1, c - b - 1), f2 = line.substr(c + 1, d - c - 1);
    return line.substr(0, b + 1) + f2 + "," + f1 + line.substr(d);
  };
  std::string text =
      swap(header_line()) + swap(row("P07", "0.5", 1.0, 0.25, 0)) + swap(row("P07", "1.25", 2.0, 0.5, 1, false)) + "\n";
  // OpenFace-style ", " spacing on one row.
  std::string spaced = row("P07", "1.75", 3.0, 1.0, 0);
  for (std::size_t p = spaced.find(','); p != std::string::npos; p = spaced.find(',', p + 2)) spaced.insert(p + 1, " ");
  text += swap(spaced);
  const auto file = dir.write("sess-3.csv", text);
  const r::Recording rec = r::load_recording(file);
  CHECK(rec.id == "sess-3");
  CHECK(rec.subject == "P07");
  REQUIRE(rec.rows() == 3);
  CHECK(rec.time_s == std::vector<double>{0.5, 1.25, 1.75});
  CHECK(rec.label == std::vector<int>{0, 1, 0});
  CHECK(rec.audio(0, 0) == Approx(1.0));
  CHECK(rec.audio(0, 1) == Approx(2.0));
  CHECK(rec.audio(2, 24) == Approx(27.0));
  CHECK(rec.face(0, 34) == Approx(0.59));
  CHECK(rec.has_face == std::vector<char>{1, 0, 1});
  CHECK(rec.has_audio == std::vector<char>{1, 1, 1});
  CHECK(rec.face.row(1).isZero());
}

TEST_CASE("rupture data: every bad row is refused with its file, line and column") {
  TempDir dir;
  const std::string h = header_line();
  const std::string good = row("A", "0", 1, 0.5, 0);
  struct Case {
    std::string name, text;
    std::size_t line, column;
    std::string needle;
  };
  const std::vector<Case> cases = {
      {"wrong column count", h + good + good.substr(0, good.rfind(',')) + "\n", 3, 0, "62 cells, expected 63"},
      {"too many cells", h + good + row("A", "1", 1, 0.5, 0).insert(2, "x,"), 3, 0, "64 cells, expected 63"},
      {"not a number", h + good + with_cell(row("A", "1", 1, 0.5, 0), 4, "1.2.3"), 3, 5, "not a number"},
      {"NaN", h + with_cell(good, 10, "nan"), 2, 11, "NaN or infinite"},
      {"inf", h + good + with_cell(row("A", "1", 1, 0.5, 0), 40, "-inf"), 3, 41, "NaN or infinite"},
      {"time not a number", h + with_cell(good, 1, "12s"), 2, 2, "not a number"},
      {"label 2", h + good + with_cell(row("A", "1", 1, 0.5, 0), 62, "2"), 3, 63, "0 or 1"},
      {"label 0.5", h + with_cell(good, 62, "0.5"), 2, 63, "0 or 1"},
      {"label empty", h + with_cell(good, 62, ""), 2, 63, "empty"},
      {"time negative", h + with_cell(good, 1, "-0.5"), 2, 2, "between 0 and"},
      {"time beyond a week", h + good + with_cell(row("A", "1", 1, 0.5, 0), 1, "1e9"), 3, 2, "between 0 and"},
      {"time going back", h + good + row("A", "2", 1, 0.5, 0) + row("A", "1.5", 1, 0.5, 0), 4, 2, "before"},
      {"subject changes", h + good + row("A", "1", 1, 0.5, 0) + row("B", "2", 1, 0.5, 0), 4, 1, "subject"},
      {"subject empty", h + with_cell(good, 0, ""), 2, 1, "empty"},
      {"one face cell empty", h + good + with_cell(row("A", "1", 1, 0.5, 0), 30, ""), 3, 31, "empty"},
      {"no feature at all", h + row("A", "0", 1, 0.5, 0, false, false), 2, 0, "no feature"},
      {"missing column", with_cell(h, 5, "mfcc9_sma3") + good, 1, 6, "unknown column"},
      {"duplicate column", with_cell(h, 6, h.substr(0, h.find(','))) + good, 1, 7, "twice"},
      {"no rows", h, 0, 0, "no rows"},
      {"empty file", "", 1, 0, "header"},
  };
  for (const auto& c : cases) {
    INFO(c.name);
    const r::DataError e = error_of(dir, c.text);
    CHECK(e.line() == c.line);
    CHECK(e.column() == c.column);
    CHECK_THAT(e.what(), Catch::Contains(c.needle));
    if (c.column) CHECK_THAT(e.what(), Catch::Contains("column " + std::to_string(c.column) + " ("));
  }
  // A header with a column left out names the missing one.
  std::string short_header = h;
  short_header.erase(short_header.find(",label"), 6);
  const r::DataError missing = error_of(dir, short_header + good.substr(0, good.rfind(',')) + "\n");
  CHECK(missing.line() == 1);
  CHECK_THAT(missing.what(), Catch::Contains("missing column label"));
}

TEST_CASE("rupture data: a directory is every .csv in it, in name order, and none is an error") {
  TempDir dir;
  dir.write("b.csv", header_line() + row("S2", "0", 1, 0.5, 0));
  dir.write("a.csv", header_line() + row("S1", "0", 1, 0.5, 1));
  dir.write("notes.txt", "not data");
  const auto all = r::load_directory(dir.path());
  REQUIRE(all.size() == 2);
  CHECK(all[0].id == "a");
  CHECK(all[1].subject == "S2");
  TempDir empty;
  empty.write("README.md", "x");
  CHECK_THROWS_AS(r::load_directory(empty.path()), r::DataError);
  dir.write("c.csv", header_line() + row("S3", "0", 1, 0.5, 7));
  CHECK_THROWS_WITH(r::load_directory(dir.path()), Catch::Contains("c.csv:2:"));
}

TEST_CASE("rupture data: what write_recording writes reads back, a missing face as empty cells") {
  TempDir dir;
  r::Recording rec;
  rec.subject = "P1";
  rec.time_s = {0, 0.1, 1.7};
  rec.audio = Eigen::MatrixXd::Random(3, 25) * 100;
  rec.face = Eigen::MatrixXd::Random(3, 35).cwiseAbs();
  rec.face.row(1).setZero();
  rec.has_audio = {1, 1, 1};
  rec.has_face = {1, 0, 1};
  rec.label = {0, 1, 1};
  const auto file = dir / "out.csv";
  r::write_recording(rec, file);
  const auto back = r::load_recording(file);
  CHECK(back.subject == "P1");
  CHECK(back.time_s == std::vector<double>{0, 0.1, 1.7});
  CHECK(back.label == rec.label);
  CHECK(back.has_face == rec.has_face);
  CHECK(back.audio.isApprox(rec.audio, 1e-5));
  CHECK(back.face.isApprox(rec.face, 1e-5));
}
