// The pattern screen behind moderation.local: rule files (TOML) are read into a RuleSet,
// compiled once, and a Screen scores texts against them. Nothing here knows about nodes, so
// the plugin source stays a thin adapter.
#pragma once

#include <toml++/toml.h>

#include <array>
#include <filesystem>
#include <functional>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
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

struct Where {
  std::string file;
  int line = 0;
  int column = 0;
  std::string key;  // e.g. "rule[3].pattern"
};

struct Options {
  int default_gap = 3;          // how many words a bare `*` may skip
  int negation_window = 3;      // words before a match in which a negator still counts
  double negation_factor = 0.2; // weight kept by a negated match
};

// One word of a compiled pattern: compared with the token's lemma, or with its surface form
// when the rule wrote it as `=word`.
struct PatternWord {
  std::string text;
  bool exact = false;
};
using Phrase = std::vector<PatternWord>;

struct Element {
  bool gap = false;
  int max_gap = 0;
  bool optional = false;
  std::vector<Phrase> alternatives;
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

struct Token {
  std::string surface;  // lower case, contractions expanded
  std::string lemma;
  int clause = 0;       // commas, "but" and dashes start a new clause (negation scope)
  bool negator = false;
};
using Sentence = std::vector<Token>;

struct Match {
  const Rule* rule = nullptr;
  double weight = 0.0;  // after negation
  bool negated = false;
  std::string text;     // the matched words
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

  std::vector<Sentence> normalise(std::string_view text) const;
  Result check(std::string_view text) const;

  std::size_t rule_count() const { return rules_.size(); }

 private:
  // The document `read` parses (within the limits of every TOML file), merged as above.
  void add_parsed(const std::string& source, const std::function<toml::table()>& read);
  std::string lemma(const std::string& word) const;
  // The rule word a misspelt word stands for ("myslef", "dissapear"), or "".
  std::string respelled(const std::string& word) const;
  Pattern compile_pattern(const std::vector<Segment>& segments, int gap) const;
  void expand(std::string word, std::vector<std::string>& out) const;

  // Read from the documents.
  std::map<std::string, std::string> contractions_;  // whole token -> expansion
  std::map<std::string, std::string> suffixes_;      // "'ll" -> "will"
  std::set<std::string> s_is_;                       // words after which 's means "is"
  std::map<std::string, std::string> lemmas_;        // irregular form -> base form
  std::set<std::string> negators_;
  std::map<std::string, std::vector<ClassEntry>> classes_;
  std::vector<RawRule> raw_;
  std::map<std::string, std::string> defined_in_;    // id -> source, to refuse duplicates in one file

  // Built by compile().
  Options options_;
  std::set<std::string> known_;                      // base forms the rules use
  std::map<std::string, std::string> by_skeleton_;   // rule word with doubled letters made single -> word
  std::vector<Rule> rules_;
  std::vector<std::size_t> exceptions_;  // indices into rules_ (a Screen may be moved)
  bool compiled_ = false;
};

}  // namespace vita_moderation
