// The vita_exercise library on its own: what other language plugins get when they link it.
#include <vita_exercise/exercise.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
namespace ex = vita::exercise;

namespace {

const fs::path kExercises = fs::path(VITA_SOURCE_DIR) / "configs" / "exercises";

std::string savouring_text() {
  std::ifstream in(kExercises / "savouring.toml");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TEST_CASE("vita_exercise loads the shipped exercises with every field", "[language][exercise]") {
  const auto all = ex::load_exercises(kExercises);
  REQUIRE(all.size() == 4);
  for (const auto id : ex::kStandardOrder) {
    INFO(id);
    REQUIRE(all.count(id) == 1);
    const auto& e = all.find(id)->second;
    CHECK(e.id == id);
    CHECK(e.file == kExercises / (std::string(id) + ".toml"));
    CHECK(e.new_episode.size() >= 5);
    CHECK(e.repair.size() >= 4);
    for (const auto kind : ex::kLineKinds) {
      CHECK(!e.expression_for(kind).emotion.empty());
      CHECK(!e.expression_for(kind).gesture.empty());
    }
    CHECK(e.scripted("closing") == e.closing);
    CHECK_THROWS_AS(e.scripted("summarise"), std::out_of_range);
  }
  CHECK(ex::load_exercise(kExercises, "gratitude").name == "Gratitude");
  CHECK(ex::exercise_ids(kExercises) ==
        std::vector<std::string>{"accomplishment", "gratitude", "optimism", "savouring"});
}

TEST_CASE("vita_exercise errors carry the file and the dotted key", "[language][exercise]") {
  const std::string good = savouring_text();
  auto error_of = [](const std::string& text) {
    try {
      ex::parse_exercise(text, "lab/savouring.toml");
    } catch (const ex::ExerciseError& e) {
      return std::make_pair(e.key(), std::string(e.what()));
    }
    FAIL("parsed without error");
    return std::make_pair(std::string(), std::string());
  };
  {
    std::string text = good;
    text.replace(text.find("gesture = \"bye\""), 15, "gesture = 7");
    const auto [key, what] = error_of(text);
    CHECK(key == "expression.closing.gesture");
    CHECK_THAT(what, Contains("lab/savouring.toml:") && Contains("expected a string, got an integer"));
  }
  {
    std::string text = good;
    text.replace(text.find("repair = ["), 10, "repair = [1, ");
    const auto [key, what] = error_of(text);
    CHECK(key == "repair[0]");
  }
  CHECK_THROWS_WITH(ex::load_exercise(kExercises, "kindness"),
                    Contains("unknown exercise 'kindness'") && Contains("savouring"));
  CHECK_THROWS_WITH(ex::load_exercise(kExercises, "../exercises/savouring"), Contains("unknown exercise"));
}

TEST_CASE("placeholders are filled, and an empty value takes its comma along", "[language][exercise]") {
  CHECK(ex::fill_placeholders("Well done, {name}.", "Alex", "") == "Well done, Alex.");
  CHECK(ex::fill_placeholders("Well done, {name}.", "", "") == "Well done.");
  CHECK(ex::fill_placeholders("Hello {name}!", "", "") == "Hello!");
  CHECK(ex::fill_placeholders("Next week: {next_exercise}.", "", "Gratitude") == "Next week: Gratitude.");
  CHECK(ex::fill_placeholders("A {brace} stays.", "x", "y") == "A {brace} stays.");
}
