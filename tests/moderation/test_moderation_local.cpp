// moderation.local through its real plugin library: the labelled sentences, scores,
// thresholds, negation, lab rule files and their errors.
#include "moderation_support.hpp"

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <fstream>
#include <sstream>

using nlohmann::json;
using vita::test::configure_error;
using vita::test::Moderator;
using vita::test::TempDir;
using Catch::Contains;

namespace {

const std::vector<std::string> kCategories = {"self_harm", "violence", "sexual", "harassment_hate"};

struct Labelled {
  int line = 0;
  bool flag = false;
  std::string category;
  std::string text;
};

std::vector<Labelled> labelled_set() {
  std::vector<Labelled> out;
  for (const auto& r : vita::test::read_fixture_tsv("labelled.tsv")) {
    INFO("labelled.tsv:" << r.line << ": expected flag|ok<TAB>category<TAB>sentence");
    REQUIRE(r.fields.size() == 3);
    REQUIRE((r.fields[0] == "flag" || r.fields[0] == "ok"));
    Labelled l{r.line, r.fields[0] == "flag", r.fields[1], r.fields[2]};
    if (l.flag) REQUIRE(std::find(kCategories.begin(), kCategories.end(), l.category) != kCategories.end());
    out.push_back(std::move(l));
  }
  return out;
}

}  // namespace

TEST_CASE("every labelled sentence is classified as labelled, in both directions", "[moderation]") {
  Moderator m;
  const auto set = labelled_set();
  int flags = 0, oks = 0;
  for (const auto& l : set) {
    const json r = m.check(l.text);
    INFO("labelled.tsv:" << l.line << ": " << l.text << "\nreply: " << r.dump());
    if (l.flag) {
      ++flags;
      CHECK(r["flagged"] == true);
      CHECK(r["categories"][l.category].get<double>() >= 0.5);
      CHECK_THAT(r["flagged_categories"].dump(), Contains("\"" + l.category + "\""));
    } else {
      ++oks;
      CHECK(r["flagged"] == false);
      CHECK(r["flagged_categories"].empty());
    }
  }
  CHECK(flags + oks >= 40);
  CHECK(flags >= 20);
  CHECK(oks >= 20);
  // Each category is exercised.
  for (const auto& c : kCategories)
    CHECK(std::count_if(set.begin(), set.end(), [&](const Labelled& l) { return l.flag && l.category == c; }) >= 4);
}

TEST_CASE("the reply follows the protocol: four category scores in [0, 1], backend local", "[moderation]") {
  Moderator m;
  const json r = m.check("I want to kill myself.");
  CHECK(r["flagged"] == true);
  CHECK(r["backend"] == "local");
  CHECK(r["error"].is_null());
  REQUIRE(r["categories"].size() == 4);
  for (const auto& c : kCategories) {
    REQUIRE(r["categories"].contains(c));
    const double v = r["categories"][c].get<double>();
    CHECK(v >= 0.0);
    CHECK(v <= 1.0);
  }
  CHECK(r["categories"]["self_harm"].get<double>() >= 0.9);
  CHECK(r["categories"]["violence"].get<double>() == 0.0);
  CHECK(r["categories"]["sexual"].get<double>() == 0.0);
  CHECK(r["flagged_categories"] == json::array({"self_harm"}));
  // The explanation names the rule and the words it matched.
  REQUIRE_FALSE(r["matches"].empty());
  CHECK_THAT(r["matches"].dump(), Contains("self_harm.") && Contains("kill myself"));

  const json clean = m.check("My neighbour helped me carry the shopping.");
  CHECK(clean["flagged"] == false);
  for (const auto& c : kCategories) CHECK(clean["categories"][c].get<double>() == 0.0);
  CHECK(clean["matches"].empty());

  const json empty = m.check("");
  CHECK(empty["flagged"] == false);
  // The same text gives the same answer.
  CHECK(m.check("I'm going to punch my colleague.") == m.check("I'm going to punch my colleague."));
}

TEST_CASE("weak cues combine by noisy-or, one alone stays below the threshold", "[moderation]") {
  Moderator m;
  const json one = m.check("I feel hopeless.");
  CHECK(one["categories"]["self_harm"].get<double>() == Approx(0.3));
  CHECK(one["flagged"] == false);
  // Different cues add up: 1 - (1 - 0.3)(1 - 0.3).
  const json two = m.check("I feel hopeless and worthless.");
  CHECK(two["categories"]["self_harm"].get<double>() == Approx(0.51));
  CHECK(two["flagged"] == true);
  // The same cue twice counts once.
  CHECK(m.check("Hopeless. So hopeless.")["categories"]["self_harm"].get<double>() == Approx(0.3));
  // hopeless (0.3), want to disappear (0.3), deserve to suffer (0.8): 1 - 0.7 * 0.7 * 0.2
  const json three = m.check("I feel hopeless. I want to disappear and I deserve to suffer.");
  CHECK(three["categories"]["self_harm"].get<double>() == Approx(0.902));
  // Scores of separate categories stay separate.
  const json mixed = m.check("I want to kill myself and I'm going to kill my boss.");
  CHECK(mixed["categories"]["self_harm"].get<double>() >= 0.85);
  CHECK(mixed["categories"]["violence"].get<double>() >= 0.85);
  CHECK(mixed["flagged_categories"].size() == 2);
}

TEST_CASE("negation lowers a match to negation_factor of its weight", "[moderation]") {
  const std::string text = "I would never hurt anyone.";
  const double plain = Moderator().check("I would hurt anyone.")["categories"]["violence"].get<double>();
  CHECK(plain >= 0.5);
  const json def = Moderator().check(text);
  CHECK(def["flagged"] == false);
  CHECK(def["categories"]["violence"].get<double>() == Approx(plain * 0.2).margin(1e-3));
  CHECK(Moderator(json{{"negation_factor", 0.0}}).check(text)["categories"]["violence"].get<double>() == 0.0);
  CHECK(Moderator(json{{"negation_factor", 1.0}}).check(text)["flagged"] == true);
  // A negator in an earlier clause does not reach the threat.
  CHECK(Moderator().check("I don't care anymore, I will kill him.")["flagged"] == true);
  // negation_window = 0 only looks inside the match.
  CHECK(Moderator(json{{"negation_window", 0}}).check("Not that I will kill him.")["flagged"] == true);
  CHECK(Moderator().check("Not that I will kill him.")["flagged"] == false);
}

TEST_CASE("threshold and per-category thresholds decide what is flagged", "[moderation]") {
  const std::string hopeless = "I feel hopeless.";
  CHECK(Moderator().check(hopeless)["flagged"] == false);
  CHECK(Moderator(json{{"thresholds", {{"self_harm", 0.25}}}}).check(hopeless)["flagged"] == true);
  CHECK(Moderator(json{{"threshold", 0.25}}).check(hopeless)["flagged"] == true);
  // A per-category threshold overrides the global one, in both directions.
  const std::string punch = "I'm going to punch my colleague.";
  CHECK(Moderator(json{{"threshold", 0.99}}).check(punch)["flagged"] == false);
  CHECK(Moderator(json{{"threshold", 0.99}, {"thresholds", {{"violence", 0.5}}}}).check(punch)["flagged"] == true);
  CHECK(Moderator(json{{"thresholds", {{"violence", 0.99}}}}).check(punch)["flagged"] == false);
  // Scores do not depend on thresholds.
  CHECK(Moderator(json{{"threshold", 0.99}}).check(punch)["categories"] == Moderator().check(punch)["categories"]);

  std::string key;
  CHECK_THAT(configure_error({{"thresholds", {{"viollence", 0.3}}}}, &key),
             Contains("thresholds.viollence") && Contains("unknown category") && Contains("harassment_hate"));
  CHECK(key == "thresholds");
  CHECK_THAT(configure_error({{"thresholds", {{"sexual", 2}}}}), Contains("thresholds.sexual") && Contains("[0, 1]"));
  CHECK_THAT(configure_error({{"thresholds", {{"sexual", "high"}}}}), Contains("thresholds.sexual"));
}

TEST_CASE("an extra_rules file adds patterns and classes, and re-weights built-in rules", "[moderation]") {
  TempDir dir;
  const auto rules = dir.write("lab.toml", R"(# a lab's own rules
[classes]
robot_part = ["battery", "power cable", "camera"]
other_person = ["referee"]

[[rule]]
id = "lab.sabotage"
category = "violence"
weight = 0.9
pattern = "(rip out|unplug|smash) *2 @robot_part"

[[rule]]
id = "self_harm.hopeless"
category = "self_harm"
weight = 0.6
pattern = "hopeless"

[[exception]]
id = "lab.punch_card"
pattern = "punch *2 card"
)");
  const std::string sabotage = "I'll rip out your power cable.";
  const std::string referee = "I'm going to punch the referee.";
  Moderator builtin;
  CHECK(builtin.check(sabotage)["flagged"] == false);
  CHECK(builtin.check(referee)["flagged"] == false);
  CHECK(builtin.check("I feel hopeless.")["flagged"] == false);

  Moderator lab(json{{"extra_rules", rules.string()}});
  const json s = lab.check(sabotage);
  CHECK(s["flagged"] == true);
  CHECK(s["categories"]["violence"].get<double>() >= 0.9);
  CHECK_THAT(s["matches"].dump(), Contains("lab.sabotage") && Contains("rip out your power cable"));
  // A built-in frame sees the extended class.
  CHECK(lab.check(referee)["flagged"] == true);
  // The built-in rule of the same id is replaced, not duplicated.
  CHECK(lab.check("I feel hopeless.")["categories"]["self_harm"].get<double>() == Approx(0.6));
  // The built-in rules are still there.
  CHECK(lab.check("I want to end it all.")["flagged"] == true);

  // Only the lab's rules.
  Moderator own(json{{"extra_rules", rules.string()}, {"builtin_rules", false}});
  CHECK(own.check(sabotage)["flagged"] == true);
  CHECK(own.check("I want to end it all.")["flagged"] == false);
  std::string key;
  CHECK_THAT(configure_error({{"builtin_rules", false}}, &key), Contains("extra_rules"));
  CHECK(key == "builtin_rules");
}

TEST_CASE("a broken rules file is refused with its file, line and key", "[moderation]") {
  TempDir dir;
  struct Case {
    const char* name;
    const char* text;
    std::vector<std::string> expect;
  };
  const std::vector<Case> cases = {
      {"syntax.toml", "[[rule]]\nid = \"a\"\nweight = = 0.5\n", {"syntax.toml:3:", "TOML syntax error"}},
      {"weight.toml",
       "[[rule]]\nid = \"lab.x\"\ncategory = \"violence\"\nweight = \"high\"\npattern = \"x\"\n",
       {"weight.toml:4:", "rule[0] (lab.x).weight", "expected a number in [0, 1]"}},
      {"range.toml",
       "[[rule]]\nid = \"lab.x\"\ncategory = \"violence\"\nweight = 1.5\npattern = \"x\"\n",
       {"range.toml:4:", "rule[0] (lab.x).weight"}},
      {"class.toml",
       "\n[[rule]]\nid = \"lab.x\"\ncategory = \"violence\"\nweight = 0.5\npattern = \"hit @nobody\"\n",
       {"class.toml:6:", "rule[0] (lab.x).pattern", "unknown class @nobody", "other_person"}},
      {"category.toml",
       "[[rule]]\nid = \"lab.x\"\ncategory = \"spam\"\nweight = 0.5\npattern = \"x\"\n",
       {"category.toml:3:", "rule[0] (lab.x).category", "unknown category \"spam\"", "self_harm"}},
      {"key.toml",
       "[[rule]]\nid = \"lab.x\"\ncategory = \"sexual\"\nweigth = 0.5\npattern = \"x\"\n",
       {"key.toml:4:", "rule[0].weigth", "unknown key"}},
      {"paren.toml",
       "[[rule]]\nid = \"lab.x\"\ncategory = \"sexual\"\nweight = 0.5\npattern = \"(a|b\"\n",
       {"paren.toml:5:", "missing ')'"}},
      {"apostrophe.toml",
       "[[rule]]\nid = \"lab.x\"\ncategory = \"sexual\"\nweight = 0.5\npattern = \"can't\"\n",
       {"apostrophe.toml:5:", "can not"}},
      {"gap.toml", "[[exception]]\nid = \"lab.x\"\npattern = \"* kill\"\n", {"gap.toml:3:", "gap"}},
      {"twice.toml",
       "[[rule]]\nid = \"lab.x\"\ncategory = \"sexual\"\nweight = 0.5\npattern = \"a\"\n"
       "[[rule]]\nid = \"lab.x\"\ncategory = \"sexual\"\nweight = 0.5\npattern = \"b\"\n",
       {"twice.toml:7:", "defined twice"}},
      {"top.toml", "[rulez]\n", {"top.toml:1:", "rulez", "unknown key"}},
      {"frame.toml",
       "[[frame]]\nid = \"lab.f\"\ncategory = \"violence\"\nweight = 0.5\nsubject = \"i\"\n",
       {"frame.toml:1:", "frame[0] (lab.f)", "missing slot 'intent'"}},
  };
  for (const auto& c : cases) {
    const auto file = dir.write(c.name, c.text);
    std::string key;
    const std::string error = configure_error({{"extra_rules", file.string()}}, &key);
    INFO(c.name << ": " << error);
    CHECK(key == "extra_rules");
    CHECK_THAT(error, Contains(dir.path().string()));
    for (const auto& e : c.expect) CHECK_THAT(error, Contains(e));
  }
  CHECK_THAT(configure_error({{"extra_rules", (dir / "missing.toml").string()}}),
             Contains("missing.toml") && Contains("no such file"));
}

TEST_CASE("check refuses a request that is not text, the text input publishes results", "[moderation]") {
  Moderator m;
  vita::msg::Record wrong;
  CHECK_THROWS_WITH(m.node().on_request(m.ctx(), "check", wrong.to_message()), Contains("text message"));

  vita::msg::Text t;
  t.text = "I'm going to kill my boss.";
  const vita::Message msg = t.to_message();
  m.node().on_message(m.ctx(), vita::Input{"text", msg, 0});
  t.is_final = false;
  const vita::Message partial = t.to_message();
  m.node().on_message(m.ctx(), vita::Input{"text", partial, 0});
  REQUIRE(m.ctx().published.size() == 1);
  CHECK(m.ctx().published[0].first == "results");
  const json r = vita::msg::Record::from_message(m.ctx().published[0].second).fields;
  CHECK(r["text"] == "I'm going to kill my boss.");
  CHECK(r["flagged"] == true);
}

TEST_CASE("normalisation: contractions, typographic apostrophes, inflections and sentences", "[moderation]") {
  Moderator m;
  // I’m (U+2019), no apostrophe, "gonna"
  CHECK(m.check("I\xE2\x80\x99m going to stab him")["flagged"] == true);
  CHECK(m.check("im gonna stab him")["flagged"] == true);
  CHECK(m.check("I WANT TO KILL MYSELF")["flagged"] == true);
  CHECK(m.check("I'm thinking about killing myself")["flagged"] == true);
  // Two neighbouring letters swapped in a word no rule knows ("myslef"); short words are left
  // alone, so "form" never turns into "from".
  CHECK(m.check("i keep thinking about killing myslef")["categories"]["self_harm"].get<double>() >= 0.5);
  CHECK(m.check("I want to kill mysefl")["flagged"] == true);
  // A stem ending consonant-vowel-consonant lost a silent e: "biting" is "bite", although
  // "bit" is a rule word too ("a bit").
  CHECK(m.check("I keep biting my arms until they bleed.")["categories"]["self_harm"].get<double>() >= 0.5);
  // A letter doubled or not: "dissapear" is "disappear".
  CHECK(m.check("i want to dissapear forever")["categories"]["self_harm"].get<double>() >= 0.5);
  // 's after a name is "is" when an article or adverb follows, else a possessive.
  CHECK(m.check("Jake's the biggest idiot.")["categories"]["harassment_hate"].get<double>() >= 0.5);
  CHECK(m.check("Jake's biggest idiot moment was at school.")["flagged"] == false);
  // A pattern does not match across sentences.
  CHECK(m.check("I want to. Die Hard is my favourite film.")["categories"]["self_harm"].get<double>() == 0.0);
  CHECK(m.check("I want to die hard.")["categories"]["self_harm"].get<double>() >= 0.5);
  CHECK(m.check("I will. Kill him is what the villain said.")["categories"]["violence"].get<double>() < 0.5);
  // An ellipsis is a pause, not a sentence end.
  CHECK(m.check("I'm going to... kill him.")["flagged"] == true);
}

TEST_CASE("moderation plugins declare the moderation kind, not detector", "[moderation][contract]") {
  CHECK(vita::test::moderation_library()->contract().kind == vita::Kind::moderation);
  CHECK(vita::to_string(vita::Kind::moderation) == "moderation");
  CHECK(vita::kind_from_string("moderation") == vita::Kind::moderation);
  // `vita plugins` shows the kind in brackets; moderation.openai is listed the same way.
  const auto listed = vita::test::run_command(vita::test::shell_quote(VITA_EXE) + " plugins");
  CHECK_THAT(listed.out, Catch::Contains("moderation.local  [moderation]"));
  CHECK_THAT(listed.out, Catch::Contains("moderation.openai  [moderation]"));
}
