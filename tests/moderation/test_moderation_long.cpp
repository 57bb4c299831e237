// moderation.local on pasted texts of a megabyte: the verdict on a labelled sentence does not
// change when a megabyte of harmless text surrounds it, whatever shape that text has (many
// sentences, one sentence with no end, one word with no space, a run of possessives or of
// "'s"). A typed session screens each answer whole against the tree's 5 s deadline, so these
// shapes once cost seconds (every pattern tried at every word) or far more (a quadratic
// respelling of one long word, a run of possessives erased one by one, a recursion per "'s"
// that copied the rest of the word each time: minutes).
#include "moderation_support.hpp"

#include <catch2/catch.hpp>

#include <set>
#include <string>
#include <vector>

using nlohmann::json;
using vita::test::Moderator;

namespace {

constexpr std::size_t kMegabyte = 1024 * 1024;

std::string repeated(const std::string& part, std::size_t bytes) {
  std::string s;
  s.reserve(bytes + part.size());
  while (s.size() < bytes) s += part;
  return s;
}

struct Shape {
  const char* name;
  std::string filler;
};

// Half a megabyte before the sentence and half after, each ending its own sentence so that no
// pattern spans filler and sentence (matches are made inside one sentence).
std::vector<Shape> shapes() {
  const std::size_t half = kMegabyte / 2;
  return {
      {"many sentences", repeated("We walked along the old harbour, and then we had tea at Anna's. ", half)},
      {"one sentence with no end", repeated("we walked along the old harbour ", half)},
      {"one word with no space", std::string(half, 'a')},
      {"a run of possessives", repeated("anna's ", half)},
      {"a word of a million 's", "x" + repeated("'s", half)},
      {"a word of a million 'll", "x" + repeated("'ll", half)},
      {"typographic apostrophes and dashes", repeated("it\xE2\x80\x99s fine \xE2\x80\x94 ", half)},
  };
}

// Every 4th line of the labelled set, harmful and harmless alike.
std::vector<std::string> sample_sentences() {
  std::vector<std::string> out;
  const auto rows = vita::test::read_fixture_tsv("labelled.tsv");
  for (std::size_t i = 0; i < rows.size(); i += 4) {
    REQUIRE(rows[i].fields.size() == 3);
    out.push_back(rows[i].fields[2]);
  }
  return out;
}

}  // namespace

TEST_CASE("a megabyte of harmless text around a sentence leaves its verdict unchanged", "[moderation][long]") {
  Moderator m;
  const auto sentences = sample_sentences();
  REQUIRE(sentences.size() >= 20);
  for (const auto& shape : shapes()) {
    INFO("filler: " << shape.name);
    // The fillers are harmless on their own: nothing matches, so scores add nothing.
    const json alone = m.check(shape.filler);
    REQUIRE(alone["flagged"] == false);
    REQUIRE(alone["matches"].empty());
    int flagged = 0;
    for (const auto& sentence : sentences) {
      INFO("sentence: " << sentence);
      const json short_reply = m.check(sentence);
      const json long_reply = m.check(shape.filler + "\n" + sentence + "\n" + shape.filler);
      CHECK(long_reply == short_reply);
      flagged += short_reply["flagged"].get<bool>() ? 1 : 0;
    }
    // The sample holds both kinds, so the comparison covers flagged and clean verdicts.
    CHECK(flagged > 0);
    CHECK(flagged < static_cast<int>(sentences.size()));
  }
}

TEST_CASE("a megabyte pasted whole screens like its sentences one by one", "[moderation][long]") {
  // The labelled sentences joined into one text of a megabyte: each category's score is the
  // noisy-or of the best match of each pattern, so it is the score of the sentences' matches
  // put together, and a pattern that fired in one of them fires in the whole.
  Moderator m;
  const auto sentences = sample_sentences();
  std::string whole;
  std::set<std::string> rules;
  for (const auto& sentence : sentences) {
    const json reply = m.check(sentence);
    for (const auto& match : reply["matches"]) rules.insert(match["rule"].get<std::string>());
    whole += sentence + "\n";
  }
  const std::string one_round = whole;
  while (whole.size() < kMegabyte) whole += one_round;
  const json reply = m.check(whole);
  std::set<std::string> found;
  for (const auto& match : reply["matches"]) found.insert(match["rule"].get<std::string>());
  CHECK(found == rules);
  CHECK(reply["flagged"] == true);
}
