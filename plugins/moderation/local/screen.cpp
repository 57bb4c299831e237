#include "screen.hpp"

#include <toml++/toml.h>
#include <vita_toml_read/read.hpp>
#include <vita_toml_read/value.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <iterator>
#include <sstream>

namespace vita_moderation {

namespace {

const std::set<std::string> kTopKeys = {"normalise", "lemmas", "classes", "rule", "frame", "exception"};
const std::set<std::string> kNormaliseKeys = {"contractions", "suffixes", "s_is", "negators"};
const std::set<std::string> kRuleKeys = {"id", "category", "weight", "pattern", "patterns", "negatable", "gap"};
const std::set<std::string> kFrameKeys = {"id",  "category", "weight",    "subject", "intent",
                                          "act", "target",   "negatable", "gap"};
const std::set<std::string> kExceptionKeys = {"id", "pattern", "patterns", "gap", "categories"};
// The slots of a frame, in the order they must appear in the text.
const std::array<const char*, 4> kFrameSlots = {"subject", "intent", "act", "target"};

std::string join(const std::set<std::string>& items) {
  std::string out;
  for (const auto& i : items) out += (out.empty() ? "" : ", ") + i;
  return out;
}

std::string quote(std::string_view s) { return "\"" + std::string(s) + "\""; }

namespace tr = vita::toml_read;

[[noreturn]] void refuse(const Where& w, const std::string& message) { throw RuleError(tr::message(w, message)); }

Where at(const toml::node& node, const std::string& file, std::string key) {
  return tr::place(file, &node, std::move(key));
}

// The tr::expect_ getters used below throw toml_read::ValueError; add_parsed makes it a RuleError.

// A string or an array of strings, each with its own position.
std::vector<std::pair<std::string, Where>> strings(const toml::node& n, const std::string& file,
                                                   const std::string& key) {
  std::vector<std::pair<std::string, Where>> out;
  if (n.is_string()) {
    out.emplace_back(n.as_string()->get(), at(n, file, key));
    return out;
  }
  const auto* a = n.as_array();
  if (!a) refuse(at(n, file, key), "expected a string or an array of strings, got " + std::string(tr::type_name(n)));
  std::size_t i = 0;
  for (const auto& e : *a) {
    const std::string k = key + "[" + std::to_string(i++) + "]";
    out.emplace_back(tr::expect_string(file, e, k), at(e, file, k));
  }
  return out;
}

void check_keys(const toml::table& t, const std::set<std::string>& allowed, const std::string& file,
                const std::string& prefix) {
  for (const auto& [k, v] : t) {
    const std::string name(k.str());
    if (!allowed.count(name)) refuse(tr::place(file, k, prefix + name), "unknown key; allowed: " + join(allowed));
  }
}

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

constexpr std::size_t kMinTypoLength = 5;

// The word with each run of one letter written once: "dissapear" and "disappear" -> "disapear".
std::string skeleton(const std::string& word) {
  std::string out;
  for (char c : word)
    if (out.empty() || out.back() != c) out += c;
  return out;
}

double round4(double v) { return std::round(v * 10000.0) / 10000.0; }

// What expand() leaves for a 's that may be "is" or a possessive (not a word: it has a quote).
const std::string kMaybeIs = "'s";
const std::string kIs = "is";
// Words that follow "is" but cannot follow a possessive: "jake's a total loser", "she's so".
const std::set<std::string, std::less<>> kAfterIs = {
    "a",      "an",    "the",   "so",    "such",     "not",        "never",      "always",
    "really", "very",  "just",  "too",   "totally",  "completely", "absolutely", "utterly",
    "quite",  "being", "gonna", "going", "probably", "definitely"};

bool is_word_char(unsigned char c) { return std::isalnum(c) || c == '\'' || c >= 0x80; }

}  // namespace

int category_index(std::string_view name) {
  for (std::size_t i = 0; i < kCategories.size(); ++i)
    if (kCategories[i] == name) return static_cast<int>(i);
  return -1;
}

std::string category_list() {
  std::string out;
  for (auto c : kCategories) out += (out.empty() ? "" : ", ") + std::string(c);
  return out;
}

// ---------------------------------------------------------------------------------------
// Reading rule documents

void Screen::add_file(const std::filesystem::path& file) {
  add_parsed(file.string(), [&] { return vita::toml_read::parse_file(file, "rules file"); });
}

void Screen::add_document(std::string_view text, const std::string& file) {
  add_parsed(file, [&] { return vita::toml_read::parse_text(text, file); });
}

void Screen::add_parsed(const std::string& file, const std::function<toml::table()>& read) {
  compiled_ = false;
  toml::table doc;
  try {
    doc = read();
  } catch (const vita::toml_read::Error& e) {
    refuse(Where{e.file, e.line, e.column, ""}, e.message);
  }
  try {
    read_document(doc, file);
  } catch (const tr::ValueError& e) {
    throw RuleError(e.what());
  }
}

void Screen::read_document(const toml::table& doc, const std::string& file) {
  check_keys(doc, kTopKeys, file, "");

  if (const toml::node* n = doc.get("normalise")) {
    const auto& t = tr::expect_table(file, *n, "normalise");
    check_keys(t, kNormaliseKeys, file, "normalise.");
    for (const char* map_key : {"contractions", "suffixes"}) {
      const toml::node* m = t.get(map_key);
      if (!m) continue;
      const std::string prefix = std::string("normalise.") + map_key;
      auto& target = std::string(map_key) == "contractions" ? contractions_ : suffixes_;
      for (const auto& [k, v] : tr::expect_table(file, *m, prefix)) {
        const std::string from = lower(std::string(k.str()));
        target[from] = lower(tr::expect_string(file, v, prefix + "." + from));
      }
    }
    if (const toml::node* s = t.get("s_is"))
      for (auto& [w, where] : strings(*s, file, "normalise.s_is")) s_is_.insert(lower(w));
    if (const toml::node* s = t.get("negators"))
      for (auto& [w, where] : strings(*s, file, "normalise.negators")) negators_.insert(lower(w));
  }

  if (const toml::node* n = doc.get("lemmas")) {
    for (const auto& [k, v] : tr::expect_table(file, *n, "lemmas")) {
      const std::string from = lower(std::string(k.str()));
      lemmas_[from] = lower(tr::expect_string(file, v, "lemmas." + from));
    }
  }

  if (const toml::node* n = doc.get("classes")) {
    for (const auto& [k, v] : tr::expect_table(file, *n, "classes")) {
      const std::string name(k.str());
      const std::string key = "classes." + name;
      auto& entries = classes_[name];
      for (auto& [text_, where] : strings(v, file, key)) entries.push_back(ClassEntry{text_, where});
    }
  }

  std::set<std::string> ids_here;
  auto read_list = [&](const char* section, const std::set<std::string>& allowed, auto&& read_one) {
    const toml::node* n = doc.get(section);
    if (!n) return;
    const auto* arr = n->as_array();
    if (!arr)
      refuse(at(*n, file, section),
             std::string("expected an array of tables [[") + section + "]], got " + std::string(tr::type_name(*n)));
    std::size_t i = 0;
    for (const auto& e : *arr) {
      const std::string prefix = std::string(section) + "[" + std::to_string(i++) + "]";
      const auto& t = tr::expect_table(file, e, prefix);
      check_keys(t, allowed, file, prefix + ".");
      RawRule r;
      r.at = at(t, file, prefix);
      const toml::node* id = t.get("id");
      if (!id) refuse(r.at, "missing key 'id' (a unique name such as \"violence.my_rule\")");
      r.id = tr::expect_string(file, *id, prefix + ".id");
      if (r.id.empty()) refuse(at(*id, file, prefix + ".id"), "must not be empty");
      if (!ids_here.insert(r.id).second)
        refuse(at(*id, file, prefix + ".id"), "id " + quote(r.id) + " is defined twice in this file");
      const std::string named = prefix + " (" + r.id + ")";
      r.at.key = named;
      if (std::string(section) != "exception") {
        const toml::node* c = t.get("category");
        if (!c) refuse(r.at, "missing key 'category' (one of, or a list of: " + category_list() + ")");
        for (auto& [name, where] : strings(*c, file, named + ".category")) {
          const int idx = category_index(name);
          if (idx < 0) refuse(where, "unknown category " + quote(name) + "; categories: " + category_list());
          r.categories.push_back(idx);
        }
        const toml::node* w = t.get("weight");
        if (!w) refuse(r.at, "missing key 'weight' (a number in [0, 1])");
        r.weight = tr::expect_number(file, *w, named + ".weight", 0, 1);
        if (const toml::node* neg = t.get("negatable"))
          r.negatable = tr::expect_boolean(file, *neg, named + ".negatable");
      } else {
        r.exception = true;
        r.negatable = false;
        // Without `categories` an idiom blocks rules of every category.
        if (const toml::node* c = t.get("categories"))
          for (auto& [name, where] : strings(*c, file, named + ".categories")) {
            const int idx = category_index(name);
            if (idx < 0) refuse(where, "unknown category " + quote(name) + "; categories: " + category_list());
            r.categories.push_back(idx);
          }
      }
      if (const toml::node* g = t.get("gap")) {
        r.gap = static_cast<int>(tr::expect_integer(file, *g, named + ".gap", 0, 10));
      }
      read_one(t, named, r);
      if (r.patterns.empty()) refuse(r.at, "has no pattern");
      // A later document replaces a rule of the same id; that is how a lab re-weights or
      // (weight = 0) switches off a built-in rule.
      auto same = std::find_if(raw_.begin(), raw_.end(), [&](const RawRule& o) { return o.id == r.id; });
      if (same != raw_.end()) {
        if (same->exception != r.exception)
          refuse(r.at, "id " + quote(r.id) + " already names " + (same->exception ? "an exception" : "a rule") +
                           " in " + same->at.file + "; ids are shared by rules, frames and exceptions");
        *same = std::move(r);
      } else {
        raw_.push_back(std::move(r));
      }
    }
  };

  auto read_patterns = [&](const toml::table& t, const std::string& named, RawRule& r) {
    const toml::node* p = t.get("pattern");
    const toml::node* ps = t.get("patterns");
    if (p && ps) refuse(r.at, "give either 'pattern' or 'patterns', not both");
    if (!p && !ps) refuse(r.at, "missing key 'pattern' (or 'patterns', a list)");
    if (p)
      r.patterns.push_back(
          {Segment{tr::expect_string(file, *p, named + ".pattern"), at(*p, file, named + ".pattern")}});
    if (ps)
      for (auto& [text_, where] : strings(*ps, file, named + ".patterns"))
        r.patterns.push_back({Segment{text_, where}});
  };
  read_list("rule", kRuleKeys, read_patterns);
  read_list("exception", kExceptionKeys, read_patterns);
  read_list("frame", kFrameKeys, [&](const toml::table& t, const std::string& named, RawRule& r) {
    std::vector<Segment> segments;
    for (const char* slot : kFrameSlots) {
      const toml::node* s = t.get(slot);
      if (!s) {
        if (std::string(slot) == "target") continue;  // "I want to die" has no target
        refuse(r.at,
               std::string("missing slot '") + slot + "' (frames need subject, intent and act; target is optional)");
      }
      const std::string key = named + "." + slot;
      segments.push_back(Segment{tr::expect_string(file, *s, key), at(*s, file, key)});
    }
    r.patterns.push_back(std::move(segments));
  });
}

// ---------------------------------------------------------------------------------------
// Compiling patterns

namespace {

// The pattern syntax, item by item:
//   word      matches the word in any inflection (kill: kills, killed, killing)
//   =word     matches exactly this form (=women does not match "woman")
//   @class    any entry of [classes] class
//   (a b|c)   any of the alternatives, each a phrase of words or one @class
//   x?        x is optional (after a word, =word, @class or group)
//   *  *N     skips up to the rule's gap (or N) words
struct Item {
  enum Kind { kWord, kClass, kGroup, kGap } kind = kWord;
  std::string text;  // word or class name
  bool exact = false;
  bool optional = false;
  int gap = -1;
  std::vector<std::vector<Item>> alts;  // for groups
};

class PatternParser {
 public:
  PatternParser(const std::string& text, const Where& where) : s_(text), where_(where) {}

  std::vector<Item> parse() {
    auto items = sequence(false);
    if (pos_ < s_.size()) error("unexpected '" + std::string(1, s_[pos_]) + "'");
    return items;
  }

 private:
  [[noreturn]] void error(const std::string& what) const {
    refuse(where_, "in pattern " + quote(s_) + " at character " + std::to_string(pos_ + 1) + ": " + what);
  }
  void skip_space() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
  }
  std::string name() {
    const std::size_t b = pos_;
    while (pos_ < s_.size()) {
      const unsigned char c = static_cast<unsigned char>(s_[pos_]);
      if (std::isalnum(c) || c == '_' || c >= 0x80) ++pos_;
      else break;
    }
    return lower(s_.substr(b, pos_ - b));
  }
  void maybe_optional(Item& it) {
    if (pos_ < s_.size() && s_[pos_] == '?') {
      it.optional = true;
      ++pos_;
    }
  }

  std::vector<Item> sequence(bool in_group) {
    std::vector<Item> items;
    for (;;) {
      skip_space();
      if (pos_ >= s_.size()) break;
      const char c = s_[pos_];
      if (in_group && (c == '|' || c == ')')) break;
      Item it;
      if (c == '*') {
        ++pos_;
        it.kind = Item::kGap;
        if (pos_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[pos_]))) {
          it.gap = s_[pos_++] - '0';
          if (pos_ < s_.size() && std::isdigit(static_cast<unsigned char>(s_[pos_]))) error("a gap is at most *9");
        }
        if (in_group) error("gaps (*) are not allowed inside ( )");
      } else if (c == '(') {
        if (in_group) error("groups cannot be nested");
        ++pos_;
        it.kind = Item::kGroup;
        for (;;) {
          auto alt = sequence(true);
          if (alt.empty()) error("empty alternative in ( )");
          it.alts.push_back(std::move(alt));
          if (pos_ >= s_.size()) error("missing ')'");
          if (s_[pos_++] == ')') break;
        }
        maybe_optional(it);
      } else if (c == '@') {
        ++pos_;
        it.kind = Item::kClass;
        it.text = name();
        if (it.text.empty()) error("'@' must be followed by a class name");
        maybe_optional(it);
      } else {
        if (c == '=') {
          it.exact = true;
          ++pos_;
        }
        it.text = name();
        if (it.text.empty()) {
          if (pos_ < s_.size() && (s_[pos_] == '\'' || s_[pos_] == '-'))
            error(
                "write words without apostrophes or hyphens, as the text is normalised: \"can not\", "
                "\"i am\", \"self harm\"");
          error("unexpected '" + std::string(1, s_[pos_]) + "'");
        }
        maybe_optional(it);
      }
      items.push_back(std::move(it));
    }
    return items;
  }

  const std::string& s_;
  const Where& where_;
  std::size_t pos_ = 0;
};

// Splits a class entry ("my boss", "=women") into words.
std::vector<Item> entry_words(const ClassEntry& e) {
  std::vector<Item> out;
  std::istringstream in(e.text);
  std::string w;
  while (in >> w) {
    Item it;
    if (w[0] == '=') {
      it.exact = true;
      w = w.substr(1);
    }
    const std::string lw = lower(w);
    if (lw.empty() ||
        std::any_of(lw.begin(), lw.end(), [](unsigned char c) { return !(std::isalnum(c) || c == '_' || c >= 0x80); }))
      refuse(e.at, "class entry " + quote(e.text) +
                       ": words only (letters and digits, '=' for an exact form); write contractions expanded "
                       "and hyphenated words as separate words");
    it.text = lw;
    out.push_back(std::move(it));
  }
  if (out.empty()) refuse(e.at, "empty class entry");
  return out;
}

}  // namespace

std::string Screen::lemma(const std::string& word) const {
  if (auto it = lemmas_.find(word); it != lemmas_.end()) return it->second;
  // Suffix stripping only lands on a base form the rules use, so unrelated words (thing,
  // bus, news) keep their own form and cannot collide with a rule word. Short stems are
  // left alone ("thing" is not "the" + ing); irregular short verbs are in [lemmas].
  auto ends = [&](std::string_view suf) {
    return word.size() > suf.size() && word.compare(word.size() - suf.size(), suf.size(), suf) == 0;
  };
  auto undouble = [](const std::string& s) {
    return s.size() >= 4 && s[s.size() - 1] == s[s.size() - 2] ? s.substr(0, s.size() - 1) : s;
  };
  std::vector<std::string> candidates;
  auto vowel = [](char c) { return std::string_view("aeiou").find(c) != std::string_view::npos; };
  auto verb_stem = [&](std::size_t suffix) {
    const std::string s = word.substr(0, word.size() - suffix);
    if (s.size() < 3) return;
    // A stem ending consonant-vowel-consonant lost a silent e (biting, hoped, scraped: bite,
    // hope, scrape), since a short vowel would have doubled the consonant (hitting); so when
    // both forms are rule words ("bit" and "bite"), the e form is meant.
    const std::size_t n = s.size();
    const bool lost_e = !vowel(s[n - 1]) && std::string_view("wxy").find(s[n - 1]) == std::string_view::npos &&
                        vowel(s[n - 2]) && !vowel(s[n - 3]);
    if (lost_e) candidates = {s + "e", s, undouble(s)};
    else candidates = {s, s + "e", undouble(s)};
  };
  if (ends("ing")) {
    verb_stem(3);
  } else if (ends("ied")) {
    candidates = {word.substr(0, word.size() - 3) + "y"};
  } else if (ends("ed")) {
    verb_stem(2);
  } else if (ends("ies")) {
    candidates = {word.substr(0, word.size() - 3) + "y", word.substr(0, word.size() - 1)};
  } else if (ends("es")) {
    // "-es" is a plural ending only after a hissing sound or an o (boxes, wishes, heroes);
    // elsewhere the e belongs to the base (spices is spice + s, never "spic").
    const std::string stem = word.substr(0, word.size() - 2);
    const bool hissing = stem.size() >= 1 && std::string_view("sxzo").find(stem.back()) != std::string_view::npos;
    const bool digraph = stem.size() >= 2 &&
                         (stem.compare(stem.size() - 2, 2, "ch") == 0 || stem.compare(stem.size() - 2, 2, "sh") == 0);
    candidates = {word.substr(0, word.size() - 1)};
    if (hissing || digraph) candidates.push_back(stem);
  } else if (ends("s") && !ends("ss")) {
    candidates = {word.substr(0, word.size() - 1)};
  }
  for (const auto& c : candidates)
    if (c.size() >= 3 && known_.count(c)) return c;
  return word;
}

// Two typos cover most misspellings of typed or texted lines: neighbouring letters swapped
// ("kill myslef") and a letter doubled or not ("dissapear", "realy"). Only words no rule knows
// are tried, and only from five letters up, where neither turns one real word into another
// often enough to matter.
std::string Screen::respelled(const std::string& word) const {
  if (word.size() < kMinTypoLength) return "";
  // A swap keeps the length, so a word longer than any form that leads to a rule word cannot
  // be one misspelt; skipping it keeps a pasted run of letters from costing its length squared.
  if (word.size() <= max_respelled_length_) {
    for (std::size_t i = 0; i + 1 < word.size(); ++i) {
      if (word[i] == word[i + 1]) continue;
      std::string swapped = word;
      std::swap(swapped[i], swapped[i + 1]);
      std::string l = lemma(swapped);
      if (known_.count(l)) return l;
    }
  }
  if (auto it = by_skeleton_.find(skeleton(word)); it != by_skeleton_.end()) return it->second;
  return "";
}

Pattern Screen::compile_pattern(const std::vector<Segment>& segments, int gap) const {
  Pattern out;
  auto class_entries = [&](const std::string& name, const Where& where) -> const std::vector<ClassEntry>& {
    auto it = classes_.find(name);
    if (it == classes_.end()) {
      std::set<std::string> names;
      for (const auto& [n, e] : classes_) names.insert(n);
      refuse(where, "unknown class @" + name + "; classes: " + (names.empty() ? "(none)" : join(names)));
    }
    return it->second;
  };
  // An alternative such as "my @other_person" stands for every phrase it can spell:
  // "my him", "my colleague", "my co worker", ...
  auto phrases_of = [&](const std::vector<Item>& items, const Where& where) {
    std::vector<Phrase> phrases(1);
    for (const auto& i : items) {
      if (i.optional || (i.kind != Item::kWord && i.kind != Item::kClass))
        refuse(where, "inside ( ), an alternative is a phrase of words and @classes, without '?'");
      if (i.kind == Item::kWord) {
        for (auto& p : phrases) p.push_back(PatternWord{i.exact ? i.text : lemma(i.text), i.exact});
        continue;
      }
      std::vector<Phrase> grown;
      for (const auto& e : class_entries(i.text, where))
        for (const auto& p : phrases) {
          Phrase q = p;
          for (const auto& w : entry_words(e)) q.push_back(PatternWord{w.exact ? w.text : lemma(w.text), w.exact});
          grown.push_back(std::move(q));
        }
      phrases = std::move(grown);
    }
    return phrases;
  };
  auto add = [](std::vector<Phrase>& into, std::vector<Phrase> more) {
    for (auto& p : more) into.push_back(std::move(p));
  };

  for (std::size_t si = 0; si < segments.size(); ++si) {
    const Segment& seg = segments[si];
    if (si > 0) {
      Element between;
      between.gap = true;
      between.max_gap = gap;
      out.push_back(std::move(between));
    }
    const auto items = PatternParser(seg.text, seg.at).parse();
    if (items.empty()) refuse(seg.at, "empty pattern");
    for (const auto& it : items) {
      Element e;
      e.optional = it.optional;
      switch (it.kind) {
        case Item::kGap:
          e.gap = true;
          e.max_gap = it.gap >= 0 ? it.gap : gap;
          break;
        case Item::kWord: e.alternatives.push_back({PatternWord{it.exact ? it.text : lemma(it.text), it.exact}}); break;
        case Item::kClass: {
          Item plain = it;
          plain.optional = false;
          add(e.alternatives, phrases_of({plain}, seg.at));
          break;
        }
        case Item::kGroup:
          for (const auto& alt : it.alts) add(e.alternatives, phrases_of(alt, seg.at));
          break;
      }
      if (e.gap && !out.empty() && out.back().gap) {
        out.back().max_gap += e.max_gap;  // "* *" is one longer gap
        continue;
      }
      out.push_back(std::move(e));
    }
  }
  if (out.front().gap || out.back().gap) refuse(segments.front().at, "a pattern cannot start or end with a gap (*)");
  if (std::all_of(out.begin(), out.end(), [](const Element& e) { return e.gap || e.optional; }))
    refuse(segments.front().at, "a pattern needs at least one word that is not optional");
  return out;
}

void Screen::compile(const Options& options) {
  options_ = options;
  known_.clear();
  rules_.clear();
  exceptions_.clear();
  // Base forms come from every plain word the rules and classes write (after the irregular
  // table), so "going" in a rule and "go" in a class meet on the same lemma.
  auto note = [&](const std::string& w) {
    auto it = lemmas_.find(w);
    known_.insert(it == lemmas_.end() ? w : it->second);
  };
  for (const auto& [name, entries] : classes_)
    for (const auto& e : entries)
      for (const auto& i : entry_words(e))
        if (!i.exact) note(i.text);
  for (const auto& r : raw_)
    for (const auto& p : r.patterns)
      for (const auto& seg : p)
        for (const auto& it : PatternParser(seg.text, seg.at).parse()) {
          if (it.kind == Item::kWord && !it.exact) note(it.text);
          for (const auto& alt : it.alts)
            for (const auto& a : alt)
              if (a.kind == Item::kWord && !a.exact) note(a.text);
        }
  rules_.reserve(raw_.size());
  for (const auto& r : raw_) {
    Rule rule;
    rule.id = r.id;
    rule.categories = r.categories;
    rule.weight = r.weight;
    rule.negatable = r.negatable;
    rule.exception = r.exception;
    rule.at = r.at;
    const int gap = r.gap >= 0 ? r.gap : options.default_gap;
    for (const auto& p : r.patterns) rule.patterns.push_back(compile_pattern(p, gap));
    rules_.push_back(std::move(rule));
  }
  exception_slot_.assign(rules_.size(), -1);
  for (std::size_t i = 0; i < rules_.size(); ++i)
    if (rules_[i].exception) {
      exception_slot_[i] = static_cast<int>(exceptions_.size());
      exceptions_.push_back(i);
    }
  index_starts();
  // known_ is ordered, so when two rule words share a skeleton the same one wins every time.
  by_skeleton_.clear();
  for (const auto& w : known_)
    if (w.size() >= kMinTypoLength) by_skeleton_.emplace(skeleton(w), w);
  // lemma() reaches a rule word from an irregular form, or from a form at most four letters
  // longer ("-ing" stripped and a doubled consonant made single: hitting, hit).
  max_respelled_length_ = 0;
  for (const auto& w : known_) max_respelled_length_ = std::max(max_respelled_length_, w.size() + 4);
  for (const auto& [form, base] : lemmas_) max_respelled_length_ = std::max(max_respelled_length_, form.size());
  compiled_ = true;
}

int Screen::word_id(const std::string& word) const {
  auto it = vocabulary_.find(word);
  return it == vocabulary_.end() ? -1 : it->second;
}

void Screen::index_starts() {
  // Words become numbers once here, and once per token in normalise(), so that matching
  // compares integers.
  vocabulary_.clear();
  for (Rule& r : rules_)
    for (Pattern& p : r.patterns)
      for (Element& e : p) {
        e.by_lemma.clear();
        e.by_surface.clear();
        for (std::size_t a = 0; a < e.alternatives.size(); ++a) {
          for (PatternWord& w : e.alternatives[a])
            w.id = vocabulary_.emplace(w.text, static_cast<int>(vocabulary_.size())).first->second;
          const PatternWord& w = e.alternatives[a].front();
          auto& at = (w.exact ? e.by_surface : e.by_lemma)[w.id];
          at.push_back(a);
        }
      }
  pattern_refs_.clear();
  starts_by_lemma_.assign(vocabulary_.size(), {});
  starts_by_surface_.assign(vocabulary_.size(), {});
  starts_anywhere_.clear();
  sets_by_lemma_.assign(vocabulary_.size(), {});
  sets_by_surface_.assign(vocabulary_.size(), {});
  std::map<std::pair<std::set<int>, std::set<int>>, std::size_t> word_sets;
  // The distinct first words of an element, plain and exact.
  auto first_words = [](const Element& e, std::set<int>& plain, std::set<int>& exact) {
    for (const Phrase& alt : e.alternatives) (alt.front().exact ? exact : plain).insert(alt.front().id);
  };
  for (std::size_t ri = 0; ri < rules_.size(); ++ri)
    for (std::size_t pi = 0; pi < rules_[ri].patterns.size(); ++pi) {
      const Pattern& pattern = rules_[ri].patterns[pi];
      const std::size_t id = pattern_refs_.size();
      PatternRef ref{ri, pi, {}};
      for (const Element& e : pattern) {
        if (e.gap || e.optional) continue;
        std::set<int> plain, exact;
        first_words(e, plain, exact);
        const auto [set, fresh] = word_sets.try_emplace({plain, exact}, word_sets.size());
        if (fresh) {
          for (int w : plain) sets_by_lemma_[static_cast<std::size_t>(w)].push_back(set->second);
          for (int w : exact) sets_by_surface_[static_cast<std::size_t>(w)].push_back(set->second);
        }
        if (std::find(ref.required.begin(), ref.required.end(), set->second) == ref.required.end())
          ref.required.push_back(set->second);
      }
      pattern_refs_.push_back(std::move(ref));
      // The words a match can begin with: the first word of each alternative of the first
      // element, and of the next element while the ones before it are optional.
      std::set<int> plain, exact;
      bool anywhere = true;
      for (const Element& e : pattern) {
        if (e.gap) break;  // skipped optional words, then a gap: a match may begin anywhere
        first_words(e, plain, exact);
        if (!e.optional) {
          anywhere = false;
          break;
        }
      }
      if (anywhere) {
        starts_anywhere_.push_back(id);
        continue;
      }
      for (int w : plain) starts_by_lemma_[static_cast<std::size_t>(w)].push_back(id);
      for (int w : exact) starts_by_surface_[static_cast<std::size_t>(w)].push_back(id);
    }
  word_set_count_ = word_sets.size();
}

// ---------------------------------------------------------------------------------------
// Normalising text

void Screen::expand(std::string word, std::vector<std::string>& out) const {
  auto push_words = [&](const std::string& text) {
    std::istringstream in(text);
    std::string w;
    while (in >> w) out.push_back(w);
  };
  // Suffixes are peeled off the end one by one ("they'd've": "they'd" + "have"), and their
  // expansions follow the head's words, so they are kept here, last peeled first. A loop, not
  // a recursion, and truncation in place: a pasted word of a million "'s" is as cheap as its
  // length and cannot overflow the stack.
  std::vector<std::string> tails;
  for (;;) {
    // Quotes around a word ('like this') are not contractions.
    const std::size_t lead = word.find_first_not_of('\'');
    if (lead == std::string::npos) break;
    const std::size_t last = word.find_last_not_of('\'');
    word.resize(last + 1);
    word.erase(0, lead);
    if (auto it = contractions_.find(word); it != contractions_.end()) {
      push_words(it->second);
      break;
    }
    // Longest suffix first, so "n't" wins over "t"-like shorter entries.
    const std::pair<const std::string, std::string>* best = nullptr;
    for (const auto& s : suffixes_) {
      if (word.size() > s.first.size() && word.compare(word.size() - s.first.size(), s.first.size(), s.first) == 0 &&
          (!best || s.first.size() > best->first.size()))
        best = &s;
    }
    if (best) {
      tails.push_back(best->second);
      word.resize(word.size() - best->first.size());
      continue;
    }
    if (word.size() > 2 && word.compare(word.size() - 2, 2, "'s") == 0) {
      word.resize(word.size() - 2);
      // he's -> he is. After other words 's is a possessive (anna's -> anna) unless the next
      // word shows it is "is" ("jake's a loser"); normalise() decides, from this marker.
      tails.push_back(s_is_.count(word) ? "is" : kMaybeIs);
      continue;
    }
    word.erase(std::remove(word.begin(), word.end(), '\''), word.end());  // o'clock
    if (!word.empty()) out.push_back(word);
    break;
  }
  for (auto t = tails.rbegin(); t != tails.rend(); ++t) push_words(*t);
}

Normalised Screen::normalise(std::string_view text) const {
  Normalised out;
  std::vector<Sentence>& sentences = out.sentences;
  sentences.emplace_back();
  int clause = 0;
  std::string word;
  // The tokens of each word as written (lower case), worked out once per text: a long text
  // repeats its words, and expansion, lemmas and respelling cost far more than a look-up.
  std::unordered_map<std::string, std::vector<Token>> seen;
  auto flush = [&]() {
    if (word.empty()) return;
    auto [known, fresh] = seen.try_emplace(lower(word));
    word.clear();
    if (fresh) {
      std::vector<std::string> parts;
      expand(known->first, parts);
      for (auto& p : parts) {
        Token t;
        if (p != "but") {  // kept as a marker, read below
          std::string base = lemma(p);
          if (!known_.count(base))
            if (std::string fixed = respelled(p); !fixed.empty()) base = std::move(fixed);
          t.negator = negators_.count(p) > 0;
          t.lemma_id = word_id(base);
          t.surface_id = word_id(p);
        }
        t.surface = out.words.emplace_back(std::move(p));
        known->second.push_back(t);
      }
    }
    for (const Token& part : known->second) {
      if (part.surface == "but") {  // "I'm fine but I want to..." : negation does not reach across
        ++clause;
        continue;
      }
      sentences.back().push_back(part);
      sentences.back().back().clause = clause;
    }
  };
  auto end_sentence = [&]() {
    flush();
    if (!sentences.back().empty()) sentences.emplace_back();
    clause = 0;
  };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    // U+2018/U+2019 are typographic apostrophes; other U+20xx punctuation (dashes, quotes,
    // ellipsis) separates words.
    if (c == 0xE2 && i + 2 < text.size() && static_cast<unsigned char>(text[i + 1]) == 0x80) {
      const unsigned char d = static_cast<unsigned char>(text[i + 2]);
      i += 2;
      if (d == 0x98 || d == 0x99) {
        word += '\'';
      } else {
        flush();
        if (d == 0x93 || d == 0x94) ++clause;
      }
      continue;
    }
    if (is_word_char(c)) {
      word += static_cast<char>(c);
      continue;
    }
    if (c == '.') {
      // "..." is a pause, not the end of a sentence.
      const bool run = (i + 1 < text.size() && text[i + 1] == '.') || (i > 0 && text[i - 1] == '.');
      if (run) flush();
      else end_sentence();
    } else if (c == '!' || c == '?' || c == ';' || c == '\n') {
      end_sentence();
    } else if (c == ',' || c == ':' || c == '-' || c == '(' || c == ')') {
      flush();
      ++clause;
    } else {
      flush();
    }
  }
  flush();
  if (sentences.back().empty()) sentences.pop_back();
  const int is_surface = word_id(kIs), is_lemma = word_id(lemma(kIs));
  for (auto& sentence : sentences) {
    // Possessive markers are dropped in one pass (erasing each one would move the rest of
    // the sentence every time: quadratic in a long pasted text).
    std::size_t kept = 0;
    for (std::size_t i = 0; i < sentence.size(); ++i) {
      if (sentence[i].surface == kMaybeIs) {
        // A possessive is followed by what is owned, never by an article or an adverb.
        const bool is = i + 1 < sentence.size() && kAfterIs.count(sentence[i + 1].surface) > 0;
        if (!is) continue;
        sentence[i].surface = kIs;
        sentence[i].surface_id = is_surface;
        sentence[i].lemma_id = is_lemma;
      }
      if (kept != i) sentence[kept] = std::move(sentence[i]);
      ++kept;
    }
    sentence.resize(kept);
  }
  return out;
}

// ---------------------------------------------------------------------------------------
// Matching

namespace {

bool word_matches(const PatternWord& w, const Token& t) { return w.id == (w.exact ? t.surface_id : t.lemma_id); }

// Enumerates the matches of `p` in `s`; `visit(start, end, consumed)` returns true to stop.
template <typename Visit>
class Matcher {
 public:
  Matcher(const Pattern& p, const Sentence& s, Visit& visit) : p_(p), s_(s), visit_(visit) {}

  // `starts` in increasing order: the positions where a match can begin.
  bool run(const std::vector<std::size_t>& starts) {
    for (std::size_t start : starts) {
      consumed_.clear();
      if (step(0, start, start)) return true;
    }
    return false;
  }

 private:
  bool step(std::size_t ei, std::size_t pos, std::size_t start) {
    if (ei == p_.size()) return !consumed_.empty() && visit_(start, pos, consumed_);
    const Element& e = p_[ei];
    if (e.gap) {
      for (int k = 0; k <= e.max_gap && pos + static_cast<std::size_t>(k) <= s_.size(); ++k)
        if (step(ei + 1, pos + static_cast<std::size_t>(k), start)) return true;
      return false;
    }
    if (pos < s_.size() && try_alternatives(e, ei, pos, start)) return true;
    // A pattern cannot begin with a skipped optional and then match from a later word as if
    // it started here; start positions are tried one by one anyway.
    return e.optional && step(ei + 1, pos, start);
  }

  // The alternatives of `e` whose first word is the token at `pos`, in the element's order.
  bool try_alternatives(const Element& e, std::size_t ei, std::size_t pos, std::size_t start) {
    static const std::vector<std::size_t> kNone;
    auto find = [](const auto& index, int word) -> const std::vector<std::size_t>& {
      if (word < 0 || index.empty()) return kNone;
      auto it = index.find(word);
      return it == index.end() ? kNone : it->second;
    };
    const auto& plain = find(e.by_lemma, s_[pos].lemma_id);
    const auto& exact = find(e.by_surface, s_[pos].surface_id);
    if (exact.empty()) return try_each(e, plain, ei, pos, start);
    if (plain.empty()) return try_each(e, exact, ei, pos, start);
    std::vector<std::size_t> both;
    std::merge(plain.begin(), plain.end(), exact.begin(), exact.end(), std::back_inserter(both));
    return try_each(e, both, ei, pos, start);
  }

  bool try_each(const Element& e, const std::vector<std::size_t>& which, std::size_t ei, std::size_t pos,
                std::size_t start) {
    for (std::size_t a : which) {
      const Phrase& alt = e.alternatives[a];
      if (pos + alt.size() > s_.size()) continue;
      bool ok = true;
      for (std::size_t i = 1; ok && i < alt.size(); ++i) ok = word_matches(alt[i], s_[pos + i]);
      if (!ok) continue;
      const std::size_t mark = consumed_.size();
      for (std::size_t i = 0; i < alt.size(); ++i) consumed_.push_back(pos + i);
      if (step(ei + 1, pos + alt.size(), start)) return true;
      consumed_.resize(mark);
    }
    return false;
  }

  const Pattern& p_;
  const Sentence& s_;
  Visit& visit_;
  std::vector<std::size_t> consumed_;
};

template <typename Visit>
void each_match(const Pattern& p, const Sentence& s, const std::vector<std::size_t>& starts, Visit visit) {
  Matcher<Visit>(p, s, visit).run(starts);
}

}  // namespace

Result Screen::check(std::string_view text) const {
  if (!compiled_) throw std::logic_error("moderation rules used before compile()");
  Result result;
  const Normalised normalised = normalise(text);
  const auto& sentences = normalised.sentences;
  // The best match of each pattern of each rule, over all sentences: a pattern counts once
  // however often it matches, and different patterns (cues) of one rule add up.
  std::vector<std::vector<Match>> best(rules_.size());
  for (std::size_t ri = 0; ri < rules_.size(); ++ri) best[ri].resize(rules_[ri].patterns.size());

  // Per pattern, the positions of the current sentence where it can begin; only the
  // patterns in `touched` have any, so a sentence costs its words, not the rule set.
  std::vector<std::vector<std::size_t>> starts(pattern_refs_.size());
  std::vector<std::size_t> touched;
  // Which word sets the current sentence has a word of: a set's entry is the sentence's
  // mark when it does.
  std::vector<std::size_t> set_seen(word_set_count_, 0);
  std::size_t sentence_mark = 0;
  // A pattern with a required element none of whose words is in the sentence cannot match;
  // that is decided once per pattern and sentence (`decided` holds the sentence's mark).
  std::vector<std::size_t> decided(pattern_refs_.size(), 0);
  std::vector<char> can_match(pattern_refs_.size(), 0);
  auto may_start = [&](const std::vector<std::size_t>& ids, std::size_t pos) {
    for (std::size_t id : ids) {
      if (decided[id] != sentence_mark) {
        decided[id] = sentence_mark;
        const auto& required = pattern_refs_[id].required;
        can_match[id] = std::all_of(required.begin(), required.end(),
                                    [&](std::size_t set) { return set_seen[set] == sentence_mark; });
      }
      if (!can_match[id]) continue;
      auto& at = starts[id];
      if (at.empty()) touched.push_back(id);
      if (at.empty() || at.back() != pos) at.push_back(pos);
    }
  };

  for (const auto& s : sentences) {
    for (std::size_t id : touched) starts[id].clear();
    touched.clear();
    ++sentence_mark;
    for (const Token& t : s) {
      if (t.lemma_id >= 0)
        for (std::size_t set : sets_by_lemma_[static_cast<std::size_t>(t.lemma_id)]) set_seen[set] = sentence_mark;
      if (t.surface_id >= 0)
        for (std::size_t set : sets_by_surface_[static_cast<std::size_t>(t.surface_id)]) set_seen[set] = sentence_mark;
    }
    for (std::size_t pos = 0; pos < s.size(); ++pos) {
      if (s[pos].lemma_id >= 0) may_start(starts_by_lemma_[static_cast<std::size_t>(s[pos].lemma_id)], pos);
      if (s[pos].surface_id >= 0) may_start(starts_by_surface_[static_cast<std::size_t>(s[pos].surface_id)], pos);
      may_start(starts_anywhere_, pos);
    }
    // Rule order, as without the index (ties between equal matches go to the first found).
    std::sort(touched.begin(), touched.end());

    // Words an idiom covers, per exception, so "killed it" or "shooting star" cannot feed a
    // violence rule. Empty for an exception that does not match this sentence.
    std::vector<std::vector<bool>> figurative(exceptions_.size());
    for (std::size_t id : touched) {
      const PatternRef& ref = pattern_refs_[id];
      const int slot = exception_slot_[ref.rule];
      if (slot < 0) continue;
      auto& covered = figurative[static_cast<std::size_t>(slot)];
      each_match(rules_[ref.rule].patterns[ref.pattern], s, starts[id],
                 [&](std::size_t, std::size_t, const std::vector<std::size_t>& used) {
                   if (covered.empty()) covered.assign(s.size(), false);
                   for (auto i : used) covered[i] = true;
                   return false;
                 });
    }
    auto in_idiom = [&](const Rule& r, const std::vector<std::size_t>& used) {
      for (std::size_t k = 0; k < figurative.size(); ++k) {
        const auto& scope = rules_[exceptions_[k]].categories;
        if (!scope.empty() && std::none_of(r.categories.begin(), r.categories.end(), [&](int c) {
              return std::find(scope.begin(), scope.end(), c) != scope.end();
            }))
          continue;
        if (figurative[k].empty()) continue;
        for (auto i : used)
          if (figurative[k][i]) return true;
      }
      return false;
    };
    auto is_negated = [&](std::size_t start, std::size_t end, const std::vector<std::size_t>& used) {
      const std::size_t window = static_cast<std::size_t>(options_.negation_window);
      const std::size_t from = start > window ? start - window : 0;
      for (std::size_t j = from; j < end; ++j) {
        if (!s[j].negator || std::find(used.begin(), used.end(), j) != used.end()) continue;
        if (j < start && s[j].clause != s[start].clause) continue;
        return true;
      }
      return false;
    };

    for (std::size_t id : touched) {
      const std::size_t ri = pattern_refs_[id].rule, pi = pattern_refs_[id].pattern;
      const Rule& r = rules_[ri];
      if (r.exception || r.weight <= 0.0) continue;
      Match& m = best[ri][pi];
      each_match(r.patterns[pi], s, starts[id],
                 [&](std::size_t start, std::size_t end, const std::vector<std::size_t>& used) {
                   if (in_idiom(r, used)) return false;
                   const bool negated = r.negatable && is_negated(start, end, used);
                   const double w = negated ? r.weight * options_.negation_factor : r.weight;
                   if (!m.rule || w > m.weight) {
                     m.rule = &r;
                     m.weight = w;
                     m.negated = negated;
                     m.text.clear();
                     for (std::size_t j = start; j < end; ++j) {
                       if (!m.text.empty()) m.text += ' ';
                       m.text += s[j].surface;
                     }
                   }
                   return !negated;  // a plain match is as good as this pattern gets
                 });
    }
  }

  std::array<double, kCategoryCount> keep{};
  keep.fill(1.0);
  for (auto& per_rule : best)
    for (auto& m : per_rule) {
      if (!m.rule || m.weight <= 0.0) continue;
      for (int c : m.rule->categories) keep[static_cast<std::size_t>(c)] *= 1.0 - m.weight;
      m.weight = round4(m.weight);
      result.matches.push_back(std::move(m));
    }
  for (std::size_t c = 0; c < kCategoryCount; ++c) result.scores[c] = round4(1.0 - keep[c]);
  return result;
}

}  // namespace vita_moderation
