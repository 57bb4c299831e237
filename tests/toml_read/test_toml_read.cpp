// vita_toml_read: the limits every TOML file VITA reads is held to, the positions its errors
// name, and its one error type. The readers that use it are tested through their commands
// in tests/cli/test_file_limits.cpp; the scan's counting of levels in tests/config/test_limits.cpp.
#include <vita_toml_read/read.hpp>

#include "thrown.hpp"

#include <vita_test/fuzz.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <functional>

namespace fs = std::filesystem;
namespace tr = vita::toml_read;
namespace fuzz = vita::test::fuzz;
using Catch::Contains;
using Catch::StartsWith;

namespace {

tr::Error error_of(const std::function<void()>& read) { return vita::test::thrown<tr::Error>(read); }

std::string keys(std::size_t parts) {
  std::string out;
  for (std::size_t i = 0; i < parts; ++i) out += i ? ".k" : "k";
  return out;
}

}  // namespace

TEST_CASE("where names a file, a line and a column, leaving out what is not known", "[toml_read]") {
  CHECK(tr::where("a.toml", 3, 7) == "a.toml:3:7");
  CHECK(tr::where("a.toml", 3) == "a.toml:3");
  CHECK(tr::where("a.toml", 0, 0) == "a.toml");
  const auto t = tr::parse_text("x = 1\n  y = \"z\"\n", "b.toml");
  CHECK(tr::where("b.toml", t.get("y")->source()) == "b.toml:2:7");
}

TEST_CASE("nesting up to the limit parses, one level more is refused at its line and column", "[toml_read]") {
  // The value lies in kMaxNesting tables: the key's parts but its last.
  const auto ok = tr::parse_text("# fine\n" + keys(tr::kMaxNesting + 1) + " = 1\n", "ok.toml");
  CHECK(ok.size() == 1);
  const auto e = error_of([] { tr::parse_text("# over\n" + keys(tr::kMaxNesting + 2) + " = 1\n", "deep.toml"); });
  CHECK(e.kind == tr::Error::Kind::too_deep);
  CHECK(e.file == "deep.toml");
  CHECK(e.line == 2);
  // At the part after the dot that makes the key open table 101.
  CHECK(e.column == static_cast<int>(2 * (tr::kMaxNesting + 1) + 1));
  CHECK(e.message == tr::too_deep_message());
  CHECK_THAT(e.message, Contains("nested more than 100 deep") && Contains("every TOML file VITA reads"));
  CHECK(std::string(e.what()) == "deep.toml:2:" + std::to_string(e.column) + ": " + e.message);
  for (const auto how : fuzz::kEveryNesting) {
    INFO(fuzz::name_of(how));
    const auto deep = error_of([&] { tr::parse_text(fuzz::deeply_nested_toml(how, 20000), "x.toml"); });
    CHECK(deep.kind == tr::Error::Kind::too_deep);
    CHECK(deep.line == 1);
    CHECK(deep.column > 0);
  }
}

TEST_CASE("a TOML syntax error keeps TOML++'s line, column and description", "[toml_read]") {
  const auto e = error_of([] { tr::parse_text("a = 1\nb = = 2\n", "syntax.toml"); });
  CHECK(e.kind == tr::Error::Kind::syntax);
  CHECK(e.line == 2);
  CHECK(e.column > 0);
  CHECK_THAT(e.message, StartsWith("TOML syntax error: "));
  CHECK_THAT(e.what(), StartsWith("syntax.toml:2:" + std::to_string(e.column) + ": TOML syntax error: "));
}

TEST_CASE("text and files over 1 MiB are refused before they are parsed", "[toml_read]") {
  const std::string big = fuzz::padded_toml(tr::kMaxFileBytes + 1);
  const auto text = error_of([&] { tr::parse_text(big, "big.toml"); });
  CHECK(text.kind == tr::Error::Kind::too_large);
  CHECK(text.line == 0);
  CHECK(std::string(text.what()) ==
        "big.toml: the file is " + std::to_string(big.size()) + " bytes; a TOML file may be at most 1048576 bytes");
  CHECK(tr::parse_text(fuzz::padded_toml(tr::kMaxFileBytes - 2048) + "x = 1\n", "fits.toml").size() == 1);

  vita::test::TempDir tmp;
  const auto file = tmp.write("big.toml", big);
  const auto e = error_of([&] { tr::parse_file(file, "rules file"); });
  CHECK(e.kind == tr::Error::Kind::too_large);
  CHECK(e.file == file.string());
  CHECK(e.message == tr::too_large_message(big.size(), "rules file"));
  CHECK_THAT(e.message, Contains("a rules file may be at most 1048576 bytes"));
  // A device has no size to check first; what is read of it is bounded all the same.
  const auto device = error_of([] { tr::parse_file("/dev/zero"); });
  CHECK(device.kind == tr::Error::Kind::too_large);
  CHECK_THAT(device.message, Contains("more than 1048576 bytes"));
}

TEST_CASE("parse_file names the file in its errors and in the parsed values' sources", "[toml_read]") {
  vita::test::TempDir tmp;
  const auto missing = error_of([&] { tr::parse_file(tmp / "none.toml", "study file"); });
  CHECK(missing.kind == tr::Error::Kind::unreadable);
  CHECK(std::string(missing.what()) == (tmp / "none.toml").string() + ": cannot read study file: no such file");
  const auto dir = error_of([&] { tr::parse_file(tmp.path()); });
  CHECK(dir.kind == tr::Error::Kind::unreadable);
  CHECK_THAT(dir.message, Contains("it is a directory"));

  const auto good = tmp.write("good.toml", "[study]\nweeks = [\"a\"]\n");
  const auto t = tr::parse_file(good);
  REQUIRE(t["study"]["weeks"].as_array() != nullptr);
  CHECK(*t["study"]["weeks"].as_array()->source().path == good.string());

  const auto bad = tmp.write("bad.toml", "[study]\nweeks = [\n");
  const auto e = error_of([&] { tr::parse_file(bad); });
  CHECK(e.kind == tr::Error::Kind::syntax);
  CHECK(e.file == bad.string());
  CHECK(e.line >= 2);
}

TEST_CASE("TooDeep, for walks of values built in code, says the same as the scan", "[toml_read]") {
  CHECK(std::string(tr::TooDeep().what()) == tr::too_deep_message());
  CHECK_FALSE(tr::find_too_deep("a = { b = [1, { c = 2 }] }\n").has_value());
  const auto spot = tr::find_too_deep("x = 1\nv = [[[[1]]]]\n", 3);
  REQUIRE(spot.has_value());
  CHECK(spot->line == 2);
  CHECK(spot->column == 8);  // the fourth bracket
}
