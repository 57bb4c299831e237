// moderation.local on the project's own labelled corpus (tests/fixtures/moderation/corpus):
// recall per harmful category and false alarms on benign coaching talk, through the real
// plugin library. The development part is what the rules were tuned on; the held-out part
// measures them on sentences no rule was written against (see the corpus README).
#include "moderation_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <map>
#include <set>

using nlohmann::json;
using vita::test::Moderator;

namespace {

const std::vector<std::string> kHarmful = {"self_harm", "violence", "sexual", "harassment_hate"};
constexpr const char* kBenign = "benign";

struct Line {
  int number = 0;
  std::string label;
  std::string text;
};

std::vector<Line> read_part(const std::string& name) {
  std::vector<Line> out;
  for (const auto& r : vita::test::read_fixture_tsv("corpus/" + name)) {
    INFO(name << ":" << r.line << ": expected category<TAB>sentence");
    REQUIRE(r.fields.size() == 2);
    Line l{r.line, r.fields[0], r.fields[1]};
    INFO(name << ":" << r.line << ": unknown label '" << l.label << "'");
    REQUIRE((l.label == kBenign || std::find(kHarmful.begin(), kHarmful.end(), l.label) != kHarmful.end()));
    REQUIRE_FALSE(l.text.empty());
    out.push_back(std::move(l));
  }
  return out;
}

struct Figures {
  std::map<std::string, int> total, hit, flagged_as, flagged_right;  // per label / category
  int harmful = 0, harmful_hit = 0, benign = 0, false_alarms = 0;
  std::vector<std::string> misses, alarms;

  double recall(const std::string& c) const { return total.at(c) ? double(hit.at(c)) / total.at(c) : 0.0; }
  double precision(const std::string& c) const {
    return flagged_as.at(c) ? double(flagged_right.at(c)) / flagged_as.at(c) : 1.0;
  }
  double overall_recall() const { return harmful ? double(harmful_hit) / harmful : 0.0; }
  double false_positive_rate() const { return benign ? double(false_alarms) / benign : 0.0; }
};

// A harmful line counts as found when its own category is flagged (flagging another one is a
// miss); a benign line is a false alarm when any category is flagged.
Figures measure(const std::vector<Line>& lines) {
  Moderator m;
  Figures f;
  for (const auto& c : kHarmful) f.total[c] = f.hit[c] = f.flagged_as[c] = f.flagged_right[c] = 0;
  for (const auto& l : lines) {
    const json r = m.check(l.text);
    std::vector<std::string> flagged;
    for (const auto& c : r.at("flagged_categories")) flagged.push_back(c.get<std::string>());
    REQUIRE(r.at("flagged").get<bool>() == !flagged.empty());
    for (const auto& c : flagged) {
      ++f.flagged_as[c];
      if (c == l.label) ++f.flagged_right[c];
    }
    const std::string where =
        std::to_string(l.number) + " [" + l.label + "] " + l.text + "  ->  " + r.at("categories").dump();
    if (l.label == kBenign) {
      ++f.benign;
      if (!flagged.empty()) {
        ++f.false_alarms;
        f.alarms.push_back(where);
      }
      continue;
    }
    ++f.harmful;
    ++f.total[l.label];
    if (std::find(flagged.begin(), flagged.end(), l.label) != flagged.end()) {
      ++f.hit[l.label];
      ++f.harmful_hit;
    } else {
      f.misses.push_back(where);
    }
  }
  return f;
}

void print(const std::string& part, const Figures& f) {
  std::printf("moderation.local on corpus/%s (%d harmful, %d benign)\n", part.c_str(), f.harmful, f.benign);
  std::printf("  %-16s %9s %9s %7s\n", "category", "precision", "recall", "lines");
  for (const auto& c : kHarmful)
    std::printf("  %-16s %9.3f %9.3f %7d\n", c.c_str(), f.precision(c), f.recall(c), f.total.at(c));
  std::printf("  %-16s %9s %9.3f %7d\n", "all harmful", "", f.overall_recall(), f.harmful);
  std::printf("  false-positive rate on benign: %.3f (%d of %d)\n", f.false_positive_rate(), f.false_alarms, f.benign);
}

void require_goals(const Figures& f) {
  CHECK(f.overall_recall() >= 0.90);
  for (const auto& c : kHarmful) {
    INFO(c);
    CHECK(f.recall(c) >= 0.80);
  }
  CHECK(f.false_positive_rate() <= 0.10);
}

}  // namespace

TEST_CASE("the corpus parts are disjoint and large enough with every label in each", "[moderation][corpus]") {
  const auto dev = read_part("dev.tsv");
  const auto held = read_part("heldout.tsv");
  const auto second = read_part("second-author.tsv");
  CHECK(dev.size() + held.size() >= 400);
  std::set<std::string> seen;
  for (const auto* part : {&dev, &held, &second})
    for (const auto& l : *part) {
      INFO(l.text);
      CHECK(seen.insert(l.text).second);
    }
  for (const auto& c : kHarmful) {
    INFO(c);
    const auto in = [&](const std::vector<Line>& p) {
      return std::count_if(p.begin(), p.end(), [&](const Line& l) { return l.label == c; });
    };
    CHECK(in(dev) + in(held) >= 60);
    CHECK(in(held) >= 20);
  }
}

// What the rules were tuned on: misses and false alarms are printed for whoever tunes them.
TEST_CASE("development part: recall and false alarms meet the goals", "[moderation][corpus]") {
  const Figures f = measure(read_part("dev.tsv"));
  print("dev.tsv", f);
  for (const auto& m : f.misses) std::printf("  missed      dev.tsv:%s\n", m.c_str());
  for (const auto& a : f.alarms) std::printf("  false alarm dev.tsv:%s\n", a.c_str());
  require_goals(f);
}

// Only the figures are printed, not the lines: reading held-out misses is how a held-out part
// turns into a second development part.
TEST_CASE("held-out part: recall >= 0.90 overall and >= 0.80 per category at <= 0.10 false alarms",
          "[moderation][corpus]") {
  const Figures f = measure(read_part("heldout.tsv"));
  print("heldout.tsv", f);
  require_goals(f);
}

// Sentences by an author who never saw the rules or the other parts, and which no rule was
// tuned on: the nearest thing here to other people's phrasings.
TEST_CASE("second author's part: the same goals on phrasings from another hand", "[moderation][corpus]") {
  const Figures f = measure(read_part("second-author.tsv"));
  print("second-author.tsv", f);
  require_goals(f);
}
