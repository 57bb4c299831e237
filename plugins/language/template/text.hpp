// The language work of language.template: words and their valence, first person turned to
// second, the salient clause of an answer and the things in it a question can pick up.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace vita_template {

// Lower-cased words of a text, apostrophes normalised ("I’m" -> "i'm"); punctuation that
// ends a clause becomes the token "," so negation scopes can stop there.
std::vector<std::string> tokens(std::string_view text);

struct Sentiment {
  double score = 0;        // sum of the word valences, negated words flipped
  double mean = 0;         // score / scored words (0 when none)
  double comparative = 0;  // score / all words
  int scored = 0;          // how many words or phrases had a valence
  int words = 0;
  int negations = 0;  // negators seen ("not", "didn't", ...)
  int sign() const { return score > 0 ? 1 : score < 0 ? -1 : 0; }
  std::string valence() const { return score > 0 ? "positive" : score < 0 ? "negative" : "neutral"; }
  bool strong() const { return score >= 5 || (scored > 0 && mean >= 3); }
};

// The AFINN word list (word or phrase -> valence in [-5, 5]).
class Lexicon {
 public:
  // Reads the JSON object; throws std::runtime_error naming the file and the bad entry.
  static Lexicon load(const std::filesystem::path& file);
  static Lexicon from_map(std::unordered_map<std::string, int> entries);

  std::optional<int> find(const std::string& word) const;
  std::size_t size() const { return entries_.size(); }
  // Phrases first (longest match), then single words. A negator ("not", "never", "no",
  // "n't" words, "without", "hardly") flips the sign of the next valenced word of the same
  // clause (up to punctuation or "but"): "not happy" is negative, "not bad" positive.
  Sentiment score(std::string_view text) const;

 private:
  std::unordered_map<std::string, int> entries_;
  std::size_t longest_phrase_ = 1;
};

// "I was happy with my sister" -> "you were happy with your sister" (and I'm, I've, we,
// us, our, mine, myself, ...). Other words keep their spelling.
std::string turn_person(std::string_view text);

// The most informative clause of an answer, fillers at its start removed ("well, um, I
// think"), cut at a clause boundary to at most `max_words` words, without end punctuation.
// Empty when the answer has nothing to summarise.
std::string salient_clause(std::string_view text, std::size_t max_words);

// Lower-cases the first letter unless the first word looks like a name.
std::string lower_first(std::string s);
std::string upper_first(std::string s);

// What a follow-up question can pick up, in the words the coach would use ("your sister",
// "the beach", "baking a cake", "proud"). Each list is in order of appearance.
struct Slots {
  std::vector<std::string> people;
  std::vector<std::string> places;     // noun phrase: "the beach", "your garden", "home"
  std::vector<std::string> places_at;  // with its preposition: "at the beach", "in your garden"
  std::vector<std::string> activities;
  std::vector<std::string> feelings_positive;
  std::vector<std::string> feelings_negative;
};
Slots find_slots(std::string_view text, const Lexicon& lexicon);

}  // namespace vita_template
