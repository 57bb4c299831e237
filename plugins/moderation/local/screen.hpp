// The pattern screen behind moderation.local: rule files (TOML) are read into a RuleSet,
// compiled once, and a Screen scores texts against them. Nothing here knows about nodes, so
// the plugin source stays a thin adapter.
#pragma once

#include <toml++/toml.h>
#include <vita_toml_read/value.hpp>

#include <array>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace vita_moderation {

inline constexpr std::size_t kCategoryCount = 4;
// The order of the protocol's `categories` record (docs/session-protocol.md).
inline constexpr std::array<std::string_view, kCategoryCount> kCategories = {"self_harm", "violence", "sexual",
                                                                             "harassment_hate"};
int category_index(std::string_view name);  // -1 when unknown
std::string category_list();                // "self_harm, violence, ..." for messages

// A problem in a rules file; what() is "FILE:LINE:COLUMN: KEY: MESSAGE".
class RuleError : public std::runtime_error {
 public:
  explicit RuleError(const std::string& what) : std::runtime_error(what) {}
};

// Where a rule, a pattern or a class entry was written, for the messages of its problems,
// which come when the patterns are compiled, after the document was read.
using Where = vita::toml_read::Place;

struct Options {
  int default_gap = 3;           // how many words a bare `*` may skip
  int negation_window = 3;       // words before a match in which a negator still counts
  double negation_factor = 0.2;  // weight kept by a negated match
};

// One word of a compiled pattern: compared with the token's lemma, or with its surface form
// when the rule wrote it as `=word`.
struct PatternWord {
  std::string text;
  bool exact = false;
  int id = -1;  // the word in the screen's vocabulary (set by compile()), compared with a token's id
};
using Phrase = std::vector<PatternWord>;

struct Element {
  bool gap = false;
  int max_gap = 0;
  bool optional = false;
  std::vector<Phrase> alternatives;
  // The alternatives by their first word (indices in increasing order), so that a word is
  // compared only with the phrases that can begin with it: a class such as @other_person
  // spells hundreds.
  std::unordered_map<int, std::vector<std::size_t>> by_lemma;    // first word plain, by id
  std::unordered_map<int, std::vector<std::size_t>> by_surface;  // first word `=exact`, by id
};
using Pattern = std::vector<Element>;

struct Rule {
  std::string id;
  std::vector<int> categories;  // indices into kCategories; empty for exceptions
  double weight = 0.0;
  bool negatable = true;
  bool exception = false;
  std::vector<Pattern> patterns;
  Where at;
};

// Rules as read, before classes and lemmas are resolved (a later file may extend a class
// that an earlier file's rule uses, so compilation waits until every file is in).
struct Segment {
  std::string text;
  Where at;
};
struct RawRule {
  std::string id;
  std::vector<int> categories;
  double weight = 0.0;
  bool negatable = true;
  bool exception = false;
  int gap = -1;  // -1: Options::default_gap
  // Each pattern is a list of segments joined by gaps (a frame's slots) or one segment.
  std::vector<std::vector<Segment>> patterns;
  Where at;
};
struct ClassEntry {
  std::string text;
  Where at;
};

// A word of a normalised text. Small, since a pasted megabyte has some 200,000: the strings
// are the text's distinct words, kept once in Normalised::words.
struct Token {
  std::string_view surface;  // lower case, contractions expanded
  int clause = 0;            // commas, "but" and dashes start a new clause (negation scope)
  bool negator = false;
  // The lemma and the surface form in the screen's vocabulary of rule words; -1 for a word
  // no rule uses. Matching compares these, not the strings.
  int lemma_id = -1;
  int surface_id = -1;
};
using Sentence = std::vector<Token>;

// Moved, never copied: a copy's tokens would still view the original's words.
struct Normalised {
  Normalised() = default;
  Normalised(Normalised&&) = default;
  Normalised& operator=(Normalised&&) = default;
  Normalised(const Normalised&) = delete;
  Normalised& operator=(const Normalised&) = delete;

  std::vector<Sentence> sentences;
  std::deque<std::string> words;  // what the tokens' surface forms view (a deque never moves them)
};

struct Match {
  const Rule* rule = nullptr;
  double weight = 0.0;  // after negation
  bool negated = false;
  std::string text;  // the matched words
};

struct Result {
  std::array<double, kCategoryCount> scores{};
  std::vector<Match> matches;  // the best match of each pattern that fired, in rule order
};

class Screen {
 public:
  // Parses one rules document and merges it: tables add or replace entries, classes grow,
  // a rule/frame/exception whose id already exists (from an earlier document) is replaced.
  // Throws RuleError naming `source`, the line and the key.
  void add_document(std::string_view text, const std::string& source);
  void add_file(const std::filesystem::path& file);
  // Resolves classes and lemmas; throws RuleError for unknown classes and malformed patterns.
  void compile(const Options& options);

  Normalised normalise(std::string_view text) const;
  Result check(std::string_view text) const;

  std::size_t rule_count() const { return rules_.size(); }

 private:
  // The document `read` parses (within the limits of every TOML file), merged as above.
  void add_parsed(const std::string& source, const std::function<toml::table()>& read);
  void read_document(const toml::table& doc, const std::string& source);
  std::string lemma(const std::string& word) const;
  // The rule word a misspelt word stands for ("myslef", "dissapear"), or "".
  std::string respelled(const std::string& word) const;
  Pattern compile_pattern(const std::vector<Segment>& segments, int gap) const;
  void expand(std::string word, std::vector<std::string>& out) const;
  void index_starts();

  // Read from the documents.
  std::map<std::string, std::string> contractions_;  // whole token -> expansion
  std::map<std::string, std::string> suffixes_;      // "'ll" -> "will"
  std::set<std::string> s_is_;                       // words after which 's means "is"
  std::map<std::string, std::string> lemmas_;        // irregular form -> base form
  std::set<std::string> negators_;
  std::map<std::string, std::vector<ClassEntry>> classes_;
  std::vector<RawRule> raw_;
  std::map<std::string, std::string> defined_in_;  // id -> source, to refuse duplicates in one file

  // Built by compile().
  Options options_;
  std::set<std::string> known_;                     // base forms the rules use
  std::map<std::string, std::string> by_skeleton_;  // rule word with doubled letters made single -> word
  std::size_t max_respelled_length_ = 0;            // longest word a swap of letters can turn into a rule word
  std::vector<Rule> rules_;
  std::vector<std::size_t> exceptions_;  // indices into rules_ (a Screen may be moved)
  std::vector<int> exception_slot_;      // per rule: its index in exceptions_, or -1
  // Where patterns can begin: check() tries a pattern only at the words its first element
  // (or, past optional elements, a later one) can match, instead of every pattern at every
  // word, which made a pasted megabyte cost seconds.
  struct PatternRef {
    std::size_t rule = 0;
    std::size_t pattern = 0;
    // The word sets (below) of the pattern's required elements: a sentence that lacks the
    // words of one of them cannot match.
    std::vector<std::size_t> required;
  };
  // The distinct sets of first words of required elements ("@first_person" is required by
  // hundreds of frames but is one set), and for each rule word the sets it is in.
  std::size_t word_set_count_ = 0;
  std::vector<std::vector<std::size_t>> sets_by_lemma_;      // word id -> word sets
  std::vector<std::vector<std::size_t>> sets_by_surface_;    // the same for `=word`
  int word_id(const std::string& word) const;                // -1 when no rule uses the word
  std::unordered_map<std::string, int> vocabulary_;          // every word the compiled patterns compare
  std::vector<PatternRef> pattern_refs_;                     // every pattern of every rule, in rule order
  std::vector<std::vector<std::size_t>> starts_by_lemma_;    // word id -> indices into pattern_refs_
  std::vector<std::vector<std::size_t>> starts_by_surface_;  // the same for `=word`
  std::vector<std::size_t> starts_anywhere_;                 // patterns that may begin with a gap (`x? * y`)
  bool compiled_ = false;
};

}  // namespace vita_moderation
