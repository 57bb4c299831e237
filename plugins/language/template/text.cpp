#include "text.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <set>
#include <stdexcept>

namespace vita_template {
namespace {

using WordSet = std::set<std::string, std::less<>>;

std::string lower(std::string_view s) {
  std::string out(s);
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

bool is_word_char(unsigned char c) { return std::isalnum(c) || c == '\'' || c == '-' || c >= 0x80; }

// Typed and transcribed text use typographic quotes; the word lists use ASCII ones.
std::string normalise(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto rest = text.substr(i);
    if (rest.starts_with("\xE2\x80\x98") || rest.starts_with("\xE2\x80\x99")) {
      out += '\'';
      i += 2;
    } else if (rest.starts_with("\xE2\x80\x9C") || rest.starts_with("\xE2\x80\x9D")) {
      out += '"';
      i += 2;
    } else if (std::isspace(static_cast<unsigned char>(text[i]))) {
      if (!out.empty() && out.back() != ' ') out += ' ';
    } else {
      out += text[i];
    }
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

// A whitespace-separated word: punctuation before and after, and the word itself.
struct Word {
  std::string lead, core, trail;
  std::string lc;  // core, lower case
  bool ends_clause() const { return trail.find_first_of(",;:.!?") != std::string::npos; }
  bool ends_sentence() const { return trail.find_first_of(".!?;") != std::string::npos; }
  std::string text() const { return lead + core + trail; }
};

std::vector<Word> split_words(std::string_view text) {
  std::vector<Word> words;
  const std::string norm = normalise(text);
  std::size_t i = 0;
  while (i < norm.size()) {
    if (norm[i] == ' ') {
      ++i;
      continue;
    }
    const std::size_t end = std::min(norm.find(' ', i), norm.size());
    const std::string chunk = norm.substr(i, end - i);
    i = end;
    std::size_t a = 0, b = chunk.size();
    while (a < b && !is_word_char(static_cast<unsigned char>(chunk[a]))) ++a;
    while (b > a && !is_word_char(static_cast<unsigned char>(chunk[b - 1]))) --b;
    // Quotes and hyphens at the edges belong to the punctuation, not to the word.
    while (a < b && (chunk[a] == '\'' || chunk[a] == '-')) ++a;
    while (b > a && (chunk[b - 1] == '\'' || chunk[b - 1] == '-')) --b;
    Word w;
    w.lead = chunk.substr(0, a);
    w.core = chunk.substr(a, b - a);
    w.trail = chunk.substr(b);
    w.lc = lower(w.core);
    if (w.core.empty()) {
      // Punctuation on its own ("-", "...") joins the previous word's trail.
      if (!words.empty()) words.back().trail += " " + chunk;
      continue;
    }
    words.push_back(std::move(w));
  }
  return words;
}

std::string join(const std::vector<Word>& words) {
  std::string s;
  for (const auto& w : words) s += (s.empty() ? "" : " ") + w.text();
  return s;
}

const WordSet& stop_words() {
  static const WordSet s = {
      "a",       "an",     "the",   "and",     "or",        "but",      "so",         "because",   "if",    "then",
      "than",    "that",   "this",  "these",   "those",     "there",    "here",       "it",        "its",   "it's",
      "is",      "was",    "were",  "are",     "am",        "be",       "been",       "being",     "have",  "has",
      "had",     "do",     "did",   "does",    "done",      "i",        "me",         "my",        "mine",  "myself",
      "we",      "us",     "our",   "ours",    "you",       "your",     "yours",      "he",        "him",   "his",
      "she",     "her",    "hers",  "they",    "them",      "their",    "to",         "of",        "in",    "on",
      "at",      "for",    "with",  "without", "from",      "by",       "about",      "into",      "onto",  "over",
      "under",   "up",     "down",  "out",     "off",       "as",       "just",       "really",    "very",  "quite",
      "also",    "too",    "well",  "um",      "uh",        "erm",      "hmm",        "mm",        "yeah",  "yes",
      "no",      "not",    "oh",    "okay",    "ok",        "like",     "actually",   "basically", "what",  "which",
      "who",     "when",   "where", "why",     "how",       "all",      "some",       "any",       "much",  "many",
      "more",    "most",   "can",   "could",   "would",     "should",   "will",       "shall",     "may",   "might",
      "must",    "i'm",    "i've",  "i'll",    "i'd",       "we're",    "we've",      "we'll",     "we'd",  "don't",
      "didn't",  "wasn't", "thing", "things",  "something", "anything", "everything", "nothing",   "lot",   "bit",
      "got",     "get",    "went",  "go",      "one",       "again",    "still",      "even",      "while", "after",
      "before",  "during", "since", "until",   "though",    "although", "whether",    "each",      "every", "other",
      "another", "such",   "own",   "same",    "both",      "either",   "neither",    "kind",      "sort",  "maybe",
      "perhaps", "think",  "guess", "mean",    "know"};
  return s;
}

bool is_stop(const std::string& lc) { return stop_words().count(lc) > 0; }

bool is_negator(const std::string& lc) {
  static const WordSet n = {"not",     "no",     "never", "without", "hardly", "barely", "nobody", "nothing", "neither",
                            "nor",     "cannot", "dont",  "didnt",   "wasnt",  "isnt",   "cant",   "couldnt", "wont",
                            "wouldnt", "havent", "hasnt", "hadnt",   "arent",  "werent", "doesnt", "shouldnt"};
  return n.count(lc) > 0 || (lc.size() > 3 && lc.ends_with("n't"));
}

}  // namespace

std::vector<std::string> tokens(std::string_view text) {
  std::vector<std::string> out;
  for (const auto& w : split_words(text)) {
    out.push_back(w.lc);
    if (w.ends_clause()) out.emplace_back(",");
  }
  return out;
}

Lexicon Lexicon::from_map(std::unordered_map<std::string, int> entries) {
  Lexicon lex;
  lex.entries_ = std::move(entries);
  for (const auto& [k, v] : lex.entries_)
    lex.longest_phrase_ =
        std::max<std::size_t>(lex.longest_phrase_, 1 + static_cast<std::size_t>(std::count(k.begin(), k.end(), ' ')));
  return lex;
}

Lexicon Lexicon::load(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot read the lexicon");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(file.string() + ": not valid JSON: " + e.what());
  }
  if (!j.is_object() || j.empty())
    throw std::runtime_error(file.string() + ": expected a JSON object of word -> valence");
  std::unordered_map<std::string, int> entries;
  for (const auto& [k, v] : j.items()) {
    if (!v.is_number())
      throw std::runtime_error(file.string() + ": entry \"" + k + "\": expected a number, got " + v.type_name());
    entries.emplace(lower(k), static_cast<int>(v.get<double>()));
  }
  return from_map(std::move(entries));
}

std::optional<int> Lexicon::find(const std::string& word) const {
  auto it = entries_.find(word);
  if (it == entries_.end()) return std::nullopt;
  return it->second;
}

Sentiment Lexicon::score(std::string_view text) const {
  const auto toks = tokens(text);
  Sentiment s;
  // A negation reaches the next valenced word of its clause ("didn't get the job I wanted").
  bool negate = false;
  for (std::size_t i = 0; i < toks.size();) {
    if (toks[i] == "," || toks[i] == "but" || toks[i] == "though" || toks[i] == "although" || toks[i] == "however") {
      negate = false;
      if (toks[i] != ",") ++s.words;
      ++i;
      continue;
    }
    ++s.words;
    std::optional<int> value;
    std::size_t used = 1;
    for (std::size_t n = std::min(longest_phrase_, toks.size() - i); n >= 2 && !value; --n) {
      std::string phrase = toks[i];
      bool crosses = false;
      for (std::size_t k = 1; k < n; ++k) {
        crosses = crosses || toks[i + k] == ",";
        phrase += " " + toks[i + k];
      }
      if (crosses) continue;
      if ((value = find(phrase))) used = n;
    }
    // "like" is mostly a filler or a comparison ("felt like"); it only counts as liking
    // after a subject or an intensifier.
    if (!value && toks[i] == "like") {
      static const WordSet likers = {"i", "we", "they", "you", "really", "do", "did", "would", "i'd"};
      if (i > 0 && likers.count(toks[i - 1])) value = find("like");
    } else if (!value) {
      value = find(toks[i]);
    }
    const bool negator = used == 1 && is_negator(toks[i]);
    if (value) {
      double v = *value;
      if (negate) {
        v = -v;
        negate = false;
      }
      s.score += v;
      ++s.scored;
    }
    if (negator) {
      negate = true;
      ++s.negations;
    }
    s.words += static_cast<int>(used) - 1;
    i += used;
  }
  s.mean = s.scored ? s.score / s.scored : 0.0;
  s.comparative = s.words ? s.score / s.words : 0.0;
  return s;
}

std::string turn_person(std::string_view text) {
  static const std::map<std::string, std::string, std::less<>> direct = {
      {"i", "you"},        {"me", "you"},       {"my", "your"},     {"mine", "yours"}, {"myself", "yourself"},
      {"we", "you"},       {"us", "you"},       {"our", "your"},    {"ours", "yours"}, {"ourselves", "yourselves"},
      {"i'm", "you're"},   {"i've", "you've"},  {"i'll", "you'll"}, {"i'd", "you'd"},  {"we're", "you're"},
      {"we've", "you've"}, {"we'll", "you'll"}, {"we'd", "you'd"},  {"im", "you're"},  {"ive", "you've"}};
  static const WordSet adverbs = {"also",    "really", "just", "never",      "always",   "still", "actually",
                                  "finally", "only",   "even", "definitely", "honestly", "truly"};
  auto words = split_words(text);
  auto subject_i = [&](std::size_t i) {  // is word i's subject "I"?
    if (i >= 1 && words[i - 1].lc == "i") return true;
    if (i >= 2 && words[i - 2].lc == "i" && adverbs.count(words[i - 1].lc)) return true;
    return i + 1 < words.size() && words[i + 1].lc == "i";  // inverted: "was I"
  };
  std::vector<std::string> out(words.size());
  for (std::size_t i = 0; i < words.size(); ++i) {
    const auto& w = words[i];
    std::string repl;
    if (w.lc == "us" && w.core == "US") {
      repl = w.core;  // the country
    } else if (auto it = direct.find(w.lc); it != direct.end()) {
      repl = it->second;
    } else if (w.lc == "am" && subject_i(i)) {
      repl = "are";
    } else if (w.lc == "was" && subject_i(i)) {
      repl = "were";
    } else if ((w.lc == "wasn't" || w.lc == "wasnt") && subject_i(i)) {
      repl = "weren't";
    } else {
      repl = w.core;
    }
    out[i] = repl;
  }
  for (std::size_t i = 0; i < words.size(); ++i) words[i].core = out[i];
  return join(words);
}

namespace {

const WordSet& leading_fillers() {
  static const WordSet f = {"well", "so",  "um",   "uh",   "erm",    "er",      "hmm",      "mm",        "mmm",
                            "yeah", "yes", "oh",   "okay", "ok",     "right",   "actually", "basically", "honestly",
                            "and",  "but", "also", "like", "anyway", "alright", "sure",     "ah",        "hm"};
  return f;
}

// Phrases that frame an answer rather than say it ("I think", "let me see").
const std::vector<std::vector<std::string>>& leading_phrases() {
  static const std::vector<std::vector<std::string>> p = {{"let", "me", "think"},
                                                          {"let", "me", "see"},
                                                          {"i", "think", "that"},
                                                          {"i", "guess", "that"},
                                                          {"i", "would", "say", "that"},
                                                          {"i", "would", "say"},
                                                          {"i'd", "say", "that"},
                                                          {"i'd", "say"},
                                                          {"i", "think"},
                                                          {"i", "guess"},
                                                          {"i", "suppose"},
                                                          {"i", "mean"},
                                                          {"you", "know"},
                                                          {"to", "be", "honest"},
                                                          {"i", "remember", "that"},
                                                          {"i", "don't", "know"}};
  return p;
}

void strip_leading(std::vector<Word>& words) {
  bool changed = true;
  while (changed && !words.empty()) {
    changed = false;
    if (leading_fillers().count(words.front().lc) && words.size() > 1) {
      words.erase(words.begin());
      changed = true;
      continue;
    }
    for (const auto& phrase : leading_phrases()) {
      if (words.size() <= phrase.size()) continue;
      bool match = true;
      for (std::size_t k = 0; k < phrase.size() && match; ++k) match = words[k].lc == phrase[k];
      if (match) {
        words.erase(words.begin(), words.begin() + static_cast<std::ptrdiff_t>(phrase.size()));
        changed = true;
        break;
      }
    }
  }
}

bool first_person(const std::string& lc) {
  static const WordSet fp = {"i",   "me",   "my",   "mine", "myself", "we",    "us",   "our",  "ours",
                             "i'm", "i've", "i'll", "i'd",  "we're",  "we've", "we'd", "we'll"};
  return fp.count(lc) > 0;
}

}  // namespace

std::string salient_clause(std::string_view text, std::size_t max_words) {
  const auto all = split_words(text);
  std::vector<std::vector<Word>> sentences(1);
  for (const auto& w : all) {
    sentences.back().push_back(w);
    if (w.ends_sentence()) sentences.emplace_back();
  }
  std::vector<Word> best;
  int best_score = 0;
  for (auto& s : sentences) {
    strip_leading(s);
    int content = 0;
    bool fp = false;
    for (const auto& w : s) {
      if (!is_stop(w.lc) && w.lc.size() > 2) ++content;
      fp = fp || first_person(w.lc);
    }
    const int score = content * 2 + (fp ? 3 : 0);
    if (content > 0 && score > best_score) {
      best_score = score;
      best = s;
    }
  }
  if (best.empty()) return "";

  static const WordSet boundary = {"and",      "but",    "because", "so",    "which",  "when", "while",
                                   "although", "though", "then",    "after", "before", "since"};
  if (best.size() > max_words) {
    std::size_t cut = 0;
    for (std::size_t j = 4; j <= max_words && j < best.size(); ++j)
      if (best[j - 1].ends_clause() || boundary.count(best[j].lc)) cut = j;
    best.resize(cut ? cut : max_words);
  }
  static const WordSet dangling = {"the",     "a",      "an",    "and",  "but",  "or",     "so",   "with", "to",
                                   "of",      "in",     "on",    "at",   "for",  "from",   "my",   "our",  "your",
                                   "because", "that",   "which", "when", "very", "really", "just", "also", "then",
                                   "after",   "before", "while", "like", "um",   "uh"};
  while (best.size() > 1 && dangling.count(best.back().lc)) best.pop_back();
  for (auto& w : best) {
    // Brackets and quotes are dropped: the line is said aloud.
    std::erase_if(w.lead, [](char c) { return c == '(' || c == '"' || c == '['; });
    std::erase_if(w.trail, [](char c) { return c == ')' || c == '"' || c == ']'; });
  }
  best.back().trail.clear();
  best.front().lead.clear();
  return join(best);
}

namespace {

const std::map<std::string, std::string, std::less<>>& verb_gerunds();

// Past-tense verbs that start a sentence without a subject ("Took the dog out."): not names.
const WordSet& common_verbs() {
  static const WordSet v = {"took",    "saw",     "met",     "spent",  "called", "tried",    "found",  "started",
                            "enjoyed", "loved",   "liked",   "felt",   "said",   "told",     "asked",  "gave",
                            "bought",  "came",    "left",    "stayed", "slept",  "woke",     "ate",    "drank",
                            "sat",     "talked",  "thought", "knew",   "heard",  "listened", "walked", "spoke",
                            "decided", "managed", "lost",    "missed", "failed", "got"};
  return v;
}

}  // namespace

std::string upper_first(std::string s) {
  if (!s.empty()) s[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(s[0])));
  return s;
}

std::string lower_first(std::string s) {
  if (s.empty()) return s;
  const auto end = s.find_first_of(" ,");
  const std::string first = lower(s.substr(0, end));
  static const WordSet starters = {"yesterday", "today",    "tonight", "last",  "next",    "every",    "everyone",
                                   "everybody", "somebody", "someone", "two",   "three",   "spending", "going",
                                   "seeing",    "getting",  "having",  "being", "finally", "recently", "once",
                                   "then",      "on",       "at",      "in"};
  const bool common = is_stop(first) || common_verbs().count(first) || verb_gerunds().count(first) ||
                      starters.count(first) || first.ends_with("ing") || first.ends_with("ed") || first.ends_with("ly");
  // "I" stays upper case; a capitalised word that is not a common one is likely a name.
  if (common && first != "i" && !first.starts_with("i'"))
    s[0] = static_cast<char>(std::tolower(static_cast<unsigned char>(s[0])));
  return s;
}

namespace {

const WordSet& people_words() {
  static const WordSet p = {
      "sister",     "sisters",     "brother",      "brothers",   "mum",           "mom",           "mummy",
      "mommy",      "mother",      "dad",          "daddy",      "father",        "parents",       "family",
      "friend",     "friends",     "colleague",    "colleagues", "coworker",      "coworkers",     "co-worker",
      "co-workers", "partner",     "husband",      "wife",       "boyfriend",     "girlfriend",    "fiance",
      "fiancee",    "son",         "sons",         "daughter",   "daughters",     "kids",          "children",
      "child",      "baby",        "grandma",      "granny",     "grandmother",   "grandpa",       "grandad",
      "granddad",   "grandfather", "grandparents", "grandson",   "granddaughter", "grandchildren", "grandkids",
      "aunt",       "auntie",      "uncle",        "cousin",     "cousins",       "niece",         "nephew",
      "neighbour",  "neighbours",  "neighbor",     "neighbors",  "boss",          "manager",       "team",
      "teammates",  "teacher",     "teachers",     "student",    "students",      "classmate",     "classmates",
      "roommate",   "flatmate",    "housemate",    "doctor",     "nurse",         "dog",           "cat",
      "puppy",      "kitten",      "pet",          "in-laws",    "nan",           "nana"};
  return p;
}

const WordSet& place_words() {
  static const WordSet p = {
      "park",        "beach",   "garden",    "forest",     "woods",   "mountain",  "mountains",   "hills",
      "hill",        "lake",    "river",     "sea",        "seaside", "coast",     "countryside", "home",
      "house",       "flat",    "apartment", "kitchen",    "office",  "work",      "cafe",        "café",
      "restaurant",  "pub",     "bar",       "cinema",     "theatre", "theater",   "museum",      "gallery",
      "gym",         "church",  "school",    "university", "campus",  "library",   "shop",        "market",
      "supermarket", "city",    "town",      "village",    "zoo",     "pool",      "concert",     "festival",
      "station",     "airport", "hospital",  "field",      "trail",   "island",    "farm",        "cabin",
      "cottage",     "balcony", "terrace",   "backyard",   "yard",    "allotment", "stadium",     "club"};
  return p;
}

const WordSet& in_places() {  // places one is "in" rather than "at"
  static const WordSet p = {"mountains", "hills",  "countryside", "woods", "forest",   "city",  "town",
                            "village",   "garden", "kitchen",     "park",  "sea",      "house", "flat",
                            "apartment", "office", "backyard",    "yard",  "allotment"};
  return p;
}

const WordSet& determiners() {
  static const WordSet d = {"my", "our", "the", "a", "an", "his", "her", "their", "this", "that"};
  return d;
}

std::string turned_det(const std::string& lc) {
  if (lc == "my" || lc == "our") return "your";
  if (lc == "a" || lc == "an") return "that";
  return lc;
}

// "my best friend" -> "your best friend": determiner (turned) + up to one describing word + noun.
std::string noun_phrase(const std::vector<Word>& w, std::size_t i, std::string_view bare_det,
                        std::size_t* start = nullptr) {
  std::string noun = w[i].lc;
  if (noun.ends_with("'s")) noun.resize(noun.size() - 2);
  std::size_t first = i;
  std::string det;
  if (i >= 1 && determiners().count(w[i - 1].lc) && !w[i - 1].ends_clause()) {
    det = turned_det(w[i - 1].lc);
    first = i - 1;
  } else if (i >= 2 && determiners().count(w[i - 2].lc) && !is_stop(w[i - 1].lc) && !w[i - 2].ends_clause() &&
             !w[i - 1].ends_clause()) {
    det = turned_det(w[i - 2].lc) + " " + w[i - 1].lc;
    first = i - 2;
  } else {
    det = std::string(bare_det);
  }
  if (start) *start = first;
  return det.empty() ? noun : det + " " + noun;
}

bool is_name(const std::vector<Word>& w, std::size_t i, const Lexicon* lexicon) {
  const auto& c = w[i].core;
  if (c.size() < 2 || !std::isupper(static_cast<unsigned char>(c[0])) ||
      !std::islower(static_cast<unsigned char>(c[1])))
    return false;
  if (i == 0 || w[i - 1].ends_sentence()) {
    // Any word is capitalised at a sentence's start: only an uncommon one is taken as a name.

    const std::string lc = w[i].lc;
    if (lower_first(w[i].core) != w[i].core || common_verbs().count(lc) || verb_gerunds().count(lc) ||
        people_words().count(lc) || place_words().count(lc) || (lexicon && lexicon->find(lc)))
      return false;
  }
  static const WordSet not_names = {"monday",  "tuesday",   "wednesday", "thursday", "friday",   "saturday",  "sunday",
                                    "january", "february",  "march",     "april",    "may",      "june",      "july",
                                    "august",  "september", "october",   "november", "december", "christmas", "easter",
                                    "english", "god",       "mr",        "mrs",      "ms",       "dr"};
  return !is_stop(w[i].lc) && !not_names.count(w[i].lc) && !first_person(w[i].lc);
}

const std::map<std::string, std::string, std::less<>>& verb_gerunds() {
  static const std::map<std::string, std::string, std::less<>> m = {{"cooked", "cooking"},
                                                                    {"cook", "cooking"},
                                                                    {"baked", "baking"},
                                                                    {"bake", "baking"},
                                                                    {"walked", "walking"},
                                                                    {"hiked", "hiking"},
                                                                    {"ran", "running"},
                                                                    {"swam", "swimming"},
                                                                    {"swim", "swimming"},
                                                                    {"played", "playing"},
                                                                    {"painted", "painting"},
                                                                    {"visited", "visiting"},
                                                                    {"watched", "watching"},
                                                                    {"danced", "dancing"},
                                                                    {"sang", "singing"},
                                                                    {"cycled", "cycling"},
                                                                    {"biked", "biking"},
                                                                    {"travelled", "travelling"},
                                                                    {"traveled", "traveling"},
                                                                    {"wrote", "writing"},
                                                                    {"gardened", "gardening"},
                                                                    {"climbed", "climbing"},
                                                                    {"knitted", "knitting"},
                                                                    {"drew", "drawing"},
                                                                    {"skied", "skiing"},
                                                                    {"fished", "fishing"},
                                                                    {"camped", "camping"},
                                                                    {"studied", "studying"},
                                                                    {"practised", "practising"},
                                                                    {"practiced", "practicing"},
                                                                    {"celebrated", "celebrating"},
                                                                    {"volunteered", "volunteering"},
                                                                    {"learned", "learning"},
                                                                    {"learnt", "learning"},
                                                                    {"built", "building"},
                                                                    {"made", "making"},
                                                                    {"finished", "finishing"},
                                                                    {"completed", "completing"},
                                                                    {"passed", "passing"},
                                                                    {"won", "winning"},
                                                                    {"organised", "organising"},
                                                                    {"organized", "organizing"},
                                                                    {"fixed", "fixing"},
                                                                    {"cleaned", "cleaning"},
                                                                    {"helped", "helping"},
                                                                    {"read", "reading"},
                                                                    {"planted", "planting"},
                                                                    {"meditated", "meditating"},
                                                                    {"rode", "riding"}};
  return m;
}

// Verbs that say little without what was done: "made" alone is no activity, "made a cake" is.
const WordSet& needs_object() {
  static const WordSet s = {"made",      "built",  "finished", "completed", "passed",  "won",       "organised",
                            "organized", "fixed",  "cleaned",  "helped",    "visited", "watched",   "read",
                            "learned",   "learnt", "wrote",    "drew",      "studied", "celebrated"};
  return s;
}

const WordSet& not_activities() {
  static const WordSet s = {"something", "nothing",    "anything", "everything",  "thing",    "things",    "morning",
                            "evening",   "during",     "feeling",  "feelings",    "being",    "going",     "getting",
                            "having",    "coming",     "looking",  "trying",      "wanting",  "thinking",  "saying",
                            "spring",    "string",     "bring",    "king",        "ring",     "wing",      "ceiling",
                            "clothing",  "lightning",  "darling",  "sibling",     "pudding",  "ending",    "beginning",
                            "wedding",   "meeting",    "building", "interesting", "amazing",  "boring",    "exciting",
                            "relaxing",  "refreshing", "charming", "stunning",    "annoying", "according", "including",
                            "regarding", "missing",    "willing",  "nothing",     "sitting",  "living",    "evening",
                            "anything",  "doing",      "seeing",   "telling",     "letting",  "starting",  "keeping",
                            "making",    "taking"};
  return s;
}

std::string object_after(const std::vector<Word>& w, std::size_t i) {
  if (w[i].ends_clause() || i + 1 >= w.size()) return "";
  const auto& n1 = w[i + 1];
  if (determiners().count(n1.lc) && i + 2 < w.size() && !n1.ends_clause() && !is_stop(w[i + 2].lc)) {
    return turned_det(n1.lc) == "that" ? n1.lc + " " + w[i + 2].lc : turned_det(n1.lc) + " " + w[i + 2].lc;
  }
  if (!is_stop(n1.lc) && !n1.lc.ends_with("ly") && !place_words().count(n1.lc) && n1.lc.size() > 2) return n1.lc;
  return "";
}

void add_unique(std::vector<std::string>& list, std::string value) {
  if (!value.empty() && std::find(list.begin(), list.end(), value) == list.end()) list.push_back(std::move(value));
}

}  // namespace

Slots find_slots(std::string_view text, const Lexicon& lexicon) {
  const auto w = split_words(text);
  Slots s;
  static const WordSet adjectival = {"was",  "is",   "so",  "very", "really", "quite", "a",    "an", "the",
                                     "it's", "were", "are", "been", "pretty", "most",  "more", "too"};
  static const WordSet feel_verbs = {"felt", "feel", "feeling", "feels"};
  static const WordSet intensifiers = {"so",    "very",  "really", "quite", "pretty", "extremely", "incredibly",
                                       "super", "truly", "deeply", "bit",   "little", "a"};
  static const WordSet pos_feelings = {
      "happy",     "glad",        "joyful",    "proud",     "grateful", "thankful",  "relaxed",  "calm",
      "peaceful",  "excited",     "content",   "relieved",  "loved",    "connected", "hopeful",  "satisfied",
      "cheerful",  "delighted",   "energised", "energized", "inspired", "refreshed", "lucky",    "comfortable",
      "confident", "appreciated", "blessed",   "free",      "safe",     "alive",     "thrilled", "amazed"};
  static const WordSet neg_feelings = {"sad",     "tired",   "exhausted",    "stressed", "lonely",    "worried",
                                       "anxious", "nervous", "frustrated",   "angry",    "upset",     "overwhelmed",
                                       "scared",  "afraid",  "disappointed", "hurt",     "bored",     "annoyed",
                                       "guilty",  "ashamed", "miserable",    "unhappy",  "depressed", "down"};
  static const std::map<std::string, std::string, std::less<>> feeling_nouns = {
      {"joy", "joyful"},      {"happiness", "happy"},   {"pride", "proud"},        {"gratitude", "grateful"},
      {"relief", "relieved"}, {"peace", "peaceful"},    {"excitement", "excited"}, {"stress", "stressed"},
      {"sadness", "sad"},     {"loneliness", "lonely"}, {"anxiety", "anxious"}};
  static const std::map<std::string, std::string, std::less<>> noun_activities = {
      {"walk", "going for a walk"},      {"swim", "going for a swim"},  {"run", "going for a run"},
      {"hike", "going for a hike"},      {"picnic", "having a picnic"}, {"ride", "going for a ride"},
      {"barbecue", "having a barbecue"}, {"bbq", "having a barbecue"}};
  static const WordSet place_preps = {"in",   "at", "on",     "to",      "into",  "from",
                                      "near", "by", "around", "through", "across"};

  for (std::size_t i = 0; i < w.size(); ++i) {
    std::string lc = w[i].lc;
    const std::string base = lc.ends_with("'s") ? lc.substr(0, lc.size() - 2) : lc;
    auto negated = [&] {
      for (std::size_t k = 1; k <= 3 && k <= i; ++k) {
        if (w[i - k].ends_clause()) break;
        if (is_negator(w[i - k].lc)) return true;
      }
      return false;
    };

    if (people_words().count(base)) {
      add_unique(s.people, noun_phrase(w, i, "your"));
      continue;
    }
    if (place_words().count(base)) {
      const std::string prev = i ? w[i - 1].lc : "";
      if (base == "work") {  // "had to work" is no place
        const bool place =
            prev == "at" || prev == "from" ||
            (prev == "to" && i >= 2 &&
             (w[i - 2].lc == "went" || w[i - 2].lc == "go" || w[i - 2].lc == "back" || w[i - 2].lc == "going"));
        if (!place) continue;
      }
      std::size_t start = i;
      const std::string np = noun_phrase(w, i, "", &start);
      std::string prep = start ? w[start - 1].lc : "";
      if (prep != "in" && prep != "at" && prep != "on") prep = in_places().count(base) ? "in" : "at";
      if (base == "home" || base == "work") prep = "at";
      add_unique(s.places, np);
      add_unique(s.places_at, prep + " " + np);
      continue;
    }
    if (is_name(w, i, &lexicon)) {
      std::string name = w[i].core;
      if (name.ends_with("'s")) name.resize(name.size() - 2);
      std::size_t j = i + 1;
      for (; j < w.size() && !w[j - 1].ends_clause() && is_name(w, j, &lexicon); ++j) name += " " + w[j].core;
      const std::string prev = i ? w[i - 1].lc : "";
      if (place_preps.count(prev) && prev != "to") {
        add_unique(s.places, name);
        add_unique(s.places_at, "in " + name);
      } else if (prev != "to" || j > i + 1) {
        add_unique(s.people, name);
      }
      i = j - 1;
      continue;
    }
    if (auto it = noun_activities.find(base); it != noun_activities.end() && i >= 1 && w[i - 1].lc == "a") {
      add_unique(s.activities, it->second);
      continue;
    }
    if (lc.size() >= 5 && lc.ends_with("ing") && !not_activities().count(lc) && !lexicon.find(lc) &&
        !(i && adjectival.count(w[i - 1].lc))) {
      const std::string obj = object_after(w, i);
      add_unique(s.activities, obj.empty() ? lc : lc + " " + obj);
      continue;
    }
    if (auto it = verb_gerunds().find(lc); it != verb_gerunds().end() && !(i && w[i - 1].lc == "to" && lc == "read")) {
      const std::string obj = object_after(w, i);
      if (obj.empty() && needs_object().count(lc)) continue;
      add_unique(s.activities, obj.empty() ? it->second : it->second + " " + obj);
      continue;
    }
    std::string feeling = lc;
    if (auto it = feeling_nouns.find(lc); it != feeling_nouns.end()) feeling = it->second;
    const bool listed_pos = pos_feelings.count(feeling) > 0;
    const bool listed_neg = neg_feelings.count(feeling) > 0;
    bool after_feel = false;
    for (std::size_t k = 1; k <= 3 && k <= i; ++k) {
      if (feel_verbs.count(w[i - k].lc)) {
        after_feel = true;
        break;
      }
      if (!intensifiers.count(w[i - k].lc)) break;
    }
    if (!listed_pos && !listed_neg && !after_feel) continue;
    if (negated()) continue;
    if (listed_pos) {
      add_unique(s.feelings_positive, feeling);
    } else if (listed_neg) {
      add_unique(s.feelings_negative, feeling);
    } else if (auto v = lexicon.find(lc); v && lc != "like") {
      add_unique(*v > 0 ? s.feelings_positive : s.feelings_negative, lc);
    }
  }
  return s;
}

}  // namespace vita_template
