// language.template through its real library: PluginRegistry -> create_node -> configure ->
// on_request, with the contract's defaults filled in as the host does.
#include <vita/core/plugin_registry.hpp>
#include <vita/messages.hpp>
#include <vita/node.hpp>
#include <vita/testing.hpp>
#include <vita_test/temp_dir.hpp>

#include <toml++/toml.h>
#include <catch2/catch.hpp>

#include <fstream>
#include <set>
#include <sstream>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nlohmann::json;

namespace {

const fs::path kExercises = fs::path(VITA_SOURCE_DIR) / "configs" / "exercises";
const fs::path kFixtures = fs::path(VITA_SOURCE_DIR) / "tests" / "fixtures" / "language";

// Loaded once for the whole program: an exception thrown by the plugin (a ConfigError from
// configure) must not outlive the library that holds its code.
std::shared_ptr<const vita::core::PluginLibrary> library() {
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  static const auto lib = registry.load("language.template");
  return lib;
}

// One configured language.template node.
class Language {
 public:
  explicit Language(json params = json::object()) {
    lib_ = library();
    if (!params.contains("exercises_dir")) params["exercises_dir"] = kExercises.string();
    for (const auto& spec : lib_->contract().params)
      if (!params.contains(spec.name) && !spec.required()) params[spec.name] = spec.default_value;
    node_ = lib_->create_node();
    node_->configure(vita::Params(params, lib_->data_dir()));
    node_->start(ctx_);
  }

  vita::msg::Utterance generate(json fields) {
    vita::msg::Record r;
    r.fields = std::move(fields);
    return vita::msg::Utterance::from_message(node_->on_request(ctx_, "generate", r.to_message()));
  }

  vita::msg::Utterance say(const std::string& action, const std::string& text,
                           const std::string& exercise = "savouring", int turn = 1, const std::string& coachee = "P01",
                           int week = 1) {
    return generate({{"action", action},
                     {"exercise", exercise},
                     {"week", week},
                     {"turn", turn},
                     {"coachee", coachee},
                     {"coachee_text", text},
                     {"history", json::array()},
                     {"seed", 17}});
  }

  std::string logged() const { return ctx_.logs(); }
  std::string error_of(json fields) {
    try {
      generate(std::move(fields));
    } catch (const std::exception& e) {
      return e.what();
    }
    FAIL("the request was not refused");
    return "";
  }

 private:
  std::shared_ptr<const vita::core::PluginLibrary> lib_;
  std::shared_ptr<vita::Node> node_;
  vita::testing::RecordingContext ctx_{"language"};
};

std::string configure_error(json params) {
  try {
    Language lang(std::move(params));
  } catch (const vita::ConfigError& e) {
    CHECK(!e.key().empty());
    return e.key() + ": " + e.what();
  }
  FAIL("configure did not fail");
  return "";
}

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  REQUIRE(pos != std::string::npos);
  return text.replace(pos, from.size(), to);
}

const std::vector<std::string> kKinds = {"greeting",  "introduction", "explanation", "first_question",
                                         "summarise", "follow_up",    "new_episode", "repair",
                                         "closing",   "stop",         "safe"};

}  // namespace

TEST_CASE("every exercise file has every field, enough prompts and an expression per kind", "[language]") {
  std::set<std::string> ids;
  for (const auto& entry : fs::directory_iterator(kExercises)) {
    if (entry.path().extension() != ".toml") continue;
    INFO(entry.path());
    const toml::table t = toml::parse_file(entry.path().string());
    const std::string id = t["id"].value_or(std::string());
    CHECK(id == entry.path().stem().string());
    ids.insert(id);
    CHECK(t["name"].value_or(std::string()).size() > 3);
    for (const char* key : {"description", "introduction", "explanation", "first_question", "closing"}) {
      INFO(key);
      const auto text = t[key].value_or(std::string());
      CHECK(text.size() > 10);
    }
    REQUIRE(t["new_episode"].as_array());
    CHECK(t["new_episode"].as_array()->size() >= 5);
    REQUIRE(t["repair"].as_array());
    CHECK(t["repair"].as_array()->size() >= 4);
    CHECK_THAT(t["closing"].value_or(std::string()), Contains("week"));
    CHECK_THAT(t["first_question"].value_or(std::string()), Contains("?"));
    for (const auto& kind : kKinds) {
      INFO(kind);
      CHECK(!t["expression"][kind]["emotion"].value_or(std::string()).empty());
      CHECK(!t["expression"][kind]["gesture"].value_or(std::string()).empty());
    }
  }
  CHECK(ids == std::set<std::string>{"savouring", "gratitude", "accomplishment", "optimism"});

  const toml::table savouring = toml::parse_file((kExercises / "savouring.toml").string());
  CHECK_THAT(savouring["first_question"].value_or(std::string()), Contains("positive memory") && Contains("last week"));
  CHECK_THAT(savouring["closing"].value_or(std::string()), Contains("Next week"));
}

TEST_CASE("the plugin loads every exercise file and says its scripted lines with their expressions", "[language]") {
  Language lang;
  for (const char* id : {"savouring", "gratitude", "accomplishment", "optimism"}) {
    INFO(id);
    const toml::table t = toml::parse_file((kExercises / (std::string(id) + ".toml")).string());
    for (const char* kind : {"introduction", "explanation", "first_question", "closing"}) {
      INFO(kind);
      const auto u = lang.say(kind, "", id);
      CHECK(u.text == t[kind].value_or(std::string()));
      CHECK(u.emotion == t["expression"][kind]["emotion"].value_or(std::string()));
      CHECK(u.gesture == t["expression"][kind]["gesture"].value_or(std::string()));
      CHECK(u.meta.at("backend") == "template");
      CHECK(u.meta.at("kind") == kind);
      CHECK(u.meta.at("latency_ms").get<double>() >= 0);
    }
  }
}

TEST_CASE("a broken exercise file is refused naming the file and the key", "[language]") {
  const std::string good = read(kExercises / "savouring.toml");
  struct Case {
    std::string from, to, key, problem;
  };
  const std::vector<Case> cases = {
      {"closing = \"\"\"", "closing_line = \"\"\"", "closing", "missing key 'closing'"},
      {"[expression.greeting]", "clossing = 1\n[expression.greeting]", "clossing", "unknown key"},
      {"first_question = \"Think", "first_question = 3 # \"Think", "first_question",
       "expected a string, got an integer"},
      {"new_episode = [", "new_episode = \"one\"\nnot_a_list = [", "new_episode", "expected an array of strings"},
      {"[expression.repair]\nemotion = \"sad\"\ngesture = \"shrug\"", "[expression.repair]\nemotion = \"sad\"",
       "expression.repair.gesture", "missing key"},
      {"[expression.stop]", "[expression.shout]\nemotion = \"x\"\ngesture = \"y\"\n[expression.stop]",
       "expression.shout", "unknown kind of line"},
      {"Please go on.", "Please go on, {nmae}.", "repair[2]", "unknown placeholder {nmae}"},
      {"id = \"savouring\"", "id = \"savoring\"", "id", "differs from the file name"},
      {"[expression.safe]\nemotion = \"calm\"\ngesture = \"nod\"", "", "expression.safe", "missing key"},
      {"name = \"Savouring\"", "name = \"   \"", "name", "must not be empty"},
  };
  for (const auto& c : cases) {
    INFO(c.key);
    vita::test::TempDir dir;
    const auto file = dir.write("savouring.toml", replaced(good, c.from, c.to));
    const std::string error = configure_error({{"exercises_dir", dir.path().string()}});
    CHECK_THAT(error, Contains("exercises_dir: "));
    CHECK_THAT(error, Contains(file.string()));
    CHECK_THAT(error, Contains(c.key));
    CHECK_THAT(error, Contains(c.problem));
  }

  SECTION("the position of a mistyped value is given as file:line:column") {
    vita::test::TempDir dir;
    const auto file =
        dir.write("savouring.toml", replaced(good, "first_question = \"Think", "first_question = 3 # \"Think"));
    std::size_t line = 1;
    const std::string text = read(file);
    for (std::size_t i = 0; i < text.find("first_question = 3"); ++i) line += text[i] == '\n';
    CHECK_THAT(configure_error({{"exercises_dir", dir.path().string()}}),
               Contains(file.string() + ":" + std::to_string(line) + ":"));
  }
  SECTION("TOML syntax errors and an empty directory") {
    vita::test::TempDir dir;
    const auto file = dir.write("gratitude.toml", "id = \"gratitude\nname = 2");
    CHECK_THAT(configure_error({{"exercises_dir", dir.path().string()}}), Contains(file.string() + ":1:"));
    vita::test::TempDir empty;
    CHECK_THAT(configure_error({{"exercises_dir", empty.path().string()}}), Contains("no exercise files"));
    CHECK_THAT(configure_error({{"exercises_dir", (empty / "missing").string()}}), Contains("not found"));
  }
}

TEST_CASE("a bad lexicon is refused naming the parameter and the file", "[language]") {
  vita::test::TempDir dir;
  const auto bad = dir.write("lexicon.json", "{\"good\": \"very\"}");
  CHECK_THAT(configure_error({{"lexicon", bad.string()}}),
             Contains("lexicon: ") && Contains(bad.string()) && Contains("good"));
  CHECK_THAT(configure_error({{"lexicon", (dir / "none.json").string()}}),
             Contains("lexicon: ") && Contains("none.json"));
}

TEST_CASE("summaries turn the coachee's first person into the second person", "[language]") {
  const std::vector<std::pair<std::string, std::string>> table = {
      {"I went hiking with my sister.", "you went hiking with your sister"},
      {"I was so happy.", "you were so happy"},
      {"We cooked dinner for our friends.", "you cooked dinner for your friends"},
      {"I'm proud of myself.", "you're proud of yourself"},
      {"I've finally finished my thesis.", "you've finally finished your thesis"},
      {"My friend lent me a book of mine.", "your friend lent you a book of yours"},
      {"I'll remember it and I'd do it again.", "you'll remember it and you'd do it again"},
      {"My colleague helped us move.", "your colleague helped you move"},
      {"Well, um, I think I was really lucky.", "you were really lucky"},
      {"I\xE2\x80\x99m grateful for my mum.", "you're grateful for your mum"},
      {"Yesterday I was at the beach with my dog.", "yesterday you were at the beach with your dog"},
      {"Anna and I went to the cinema.", "Anna and you went to the cinema"},
      {"Took my dog for a long walk.", "took your dog for a long walk"},
      {"Was I nervous? Yes. But I wasn't alone, my whole family came to see me play.",
       "you weren't alone, your whole family came to see you play"},
  };
  Language lang;
  int turn = 0;
  for (const auto& [said, turned] : table) {
    INFO(said);
    const auto u = lang.say("summarise", said, "savouring", ++turn);
    CHECK(u.meta.at("clause") == turned);
    CHECK_THAT(u.text, Contains(turned));
    CHECK(u.meta.at("kind") == "summarise");
  }
}

TEST_CASE("a pasted answer is read up to max_answer_bytes, with a warning, and made into the same line as that part",
          "[language][long]") {
  // A megabyte of sentences, with a salient clause only past the bound: the summary cannot
  // come from there, and the line is the one the first 16 KB give.
  std::string pasted;
  while (pasted.size() < 1024 * 1024) pasted += "We walked along the old harbour and then had tea. ";
  pasted += "I finally finished the enormous painting of my grandmother's garden.";
  for (const char* action : {"summarise", "follow_up", "new_episode", "repair"}) {
    INFO(action);
    Language lang, reference;
    const auto u = lang.say(action, pasted);
    REQUIRE(u.meta.contains("answer_read"));
    const std::size_t read = u.meta["answer_read"]["bytes"].get<std::size_t>();
    CHECK(u.meta["answer_read"]["of"] == pasted.size());
    CHECK(read <= 16 * 1024);
    CHECK(read > 15 * 1024);
    CHECK(pasted[read] == ' ');  // cut between words
    const auto expected = reference.say(action, pasted.substr(0, read));
    CHECK(u.text == expected.text);
    CHECK_FALSE(expected.meta.contains("answer_read"));
    CHECK_THAT(lang.logged(), Contains(std::to_string(pasted.size())) && Contains("max_answer_bytes") &&
                                  Contains("record keeps it whole"));
    CHECK(reference.logged().find("max_answer_bytes") == std::string::npos);
  }
  // 0 reads all of it: the summary may come from the end.
  Language whole(json{{"max_answer_bytes", 0}});
  const auto u = whole.say("summarise", pasted);
  CHECK_FALSE(u.meta.contains("answer_read"));
  CHECK_THAT(u.meta["clause"].get<std::string>(), Contains("painting"));
}

TEST_CASE("a pasted text with no space is cut without splitting a character", "[language][long]") {
  // Two-byte letters past the bound: the cut falls inside none of them.
  std::string letters;
  for (int i = 0; i < 9000; ++i) letters += "\xC3\xA9";  // e acute
  Language lang;
  const auto u = lang.say("summarise", letters);
  REQUIRE(u.meta.contains("answer_read"));
  const std::size_t read = u.meta["answer_read"]["bytes"].get<std::size_t>();
  CHECK(read % 2 == 0);
  CHECK(read <= 16 * 1024);
  CHECK(read >= 16 * 1024 - 1);
}

TEST_CASE("a summary keeps the salient clause of a long answer", "[language]") {
  Language lang;
  const auto u = lang.say("summarise",
                          "Hmm. Let me think. Okay. On Saturday my partner and I took the train to the seaside, "
                          "and we walked for hours along the cliffs while the sun was setting over the water.");
  const std::string clause = u.meta.at("clause");
  CHECK_THAT(clause, Contains("your partner and you took the train to the seaside"));
  CHECK_THAT(u.text, Contains(clause));
  CHECK(std::count(clause.begin(), clause.end(), ' ') < 18);
  CHECK_THAT(u.text, !Contains("Hmm"));

  const auto empty = lang.say("summarise", "Um.");
  CHECK(!empty.text.empty());
  CHECK(!empty.meta.contains("clause"));
}

TEST_CASE("follow-up questions pick up the person, place, activity or feeling said", "[language]") {
  struct Case {
    std::string said, slot, mention;
  };
  const std::vector<Case> cases = {
      {"My grandma called me on Sunday.", "person", "your grandma"},
      {"I had a long chat with my best friend.", "person", "your best friend"},
      {"Sam came over.", "person", "Sam"},
      {"We spent the afternoon at the beach.", "place", "the beach"},
      {"We had lunch in our garden.", "place", "your garden"},
      {"I went hiking.", "activity", "hiking"},
      {"I baked a cake.", "activity", "baking a cake"},
      {"I felt so proud.", "feeling_positive", "proud"},
      {"Honestly I was exhausted.", "feeling_negative", "exhausted"},
  };
  for (const char* exercise : {"savouring", "gratitude", "accomplishment", "optimism"}) {
    Language lang;
    int turn = 0;
    for (const auto& c : cases) {
      INFO(exercise << ": " << c.said);
      const auto u = lang.say("follow_up", c.said, exercise, ++turn);
      CHECK(u.meta.at("slot").at("type") == c.slot);
      CHECK(u.meta.at("slot").at("value") == c.mention);
      CHECK_THAT(u.text, Contains(c.mention));
      CHECK(u.text.back() == '?');
      CHECK(u.text.find('{') == std::string::npos);
    }
  }

  SECTION("nothing to pick up: a question about the exercise") {
    Language lang;
    const auto u = lang.say("follow_up", "It was fine.", "gratitude");
    CHECK(u.meta.at("slot").at("type") == "generic");
    CHECK(u.text.back() == '?');
  }
  SECTION("a negated feeling is not taken as felt") {
    Language lang;
    const auto u = lang.say("follow_up", "I wasn't happy.");
    CHECK(u.meta.at("slot").at("type") == "generic");
  }
  SECTION("an exercise the plugin has no questions for gets the shared ones") {
    Language lang(json{{"exercises_dir", (kFixtures / "exercises").string()}});
    const auto u = lang.say("follow_up", "I helped my neighbour with her shopping.", "kindness");
    CHECK_THAT(u.text, Contains("your neighbour"));
    CHECK(u.gesture == "tilt_head");
  }
  SECTION("a session's questions turn to different things that were said") {
    Language lang;
    const std::string said = "I went to the park with my sister and we had a picnic.";
    std::set<std::string> types;
    for (int turn = 1; turn <= 3; ++turn)
      types.insert(lang.say("follow_up", said, "savouring", turn).meta.at("slot").at("type"));
    CHECK(types == std::set<std::string>{"person", "place", "activity"});
  }
}

TEST_CASE("acknowledgements fit the valence of what was said", "[language]") {
  struct Case {
    std::string said;
    int sign;
    std::vector<std::string> any_of;  // words one of the fitting acknowledgements contains
  };
  const std::vector<std::string> good = {"nice", "glad", "lovely", "good", "wonderful", "special"};
  const std::vector<std::string> bad = {"hard", "sorry", "difficult", "tough", "easy"};
  const std::vector<Case> cases = {
      {"I had a wonderful day and I was so happy.", 1, good},
      {"It was a lovely, relaxing afternoon.", 1, good},
      {"I was sad and lonely all week.", -1, bad},
      {"I was not happy with how it went.", -1, bad},
      {"I didn't enjoy the party.", -1, bad},
      {"It was not bad at all.", 1, good},
      {"No problems this time.", 1, good},
      {"I went to the shop on Tuesday.", 0, {"see", "thank", "Thank"}},
  };
  Language lang;
  int turn = 0;
  for (const auto& c : cases) {
    for (const char* action : {"summarise", "follow_up", "new_episode"}) {
      INFO(c.said << " / " << action);
      const auto u = lang.say(action, c.said, "savouring", ++turn);
      CHECK(u.meta.at("sentiment").at("sign") == c.sign);
      const std::string first = u.text.substr(0, u.text.find_first_of(".!") + 1);
      CHECK(std::any_of(c.any_of.begin(), c.any_of.end(),
                        [&](const auto& w) { return first.find(w) != std::string::npos; }));
    }
  }
  const auto plain = Language(json{{"acknowledge", false}}).say("new_episode", "I had a wonderful day.");
  const toml::table t = toml::parse_file((kExercises / "savouring.toml").string());
  bool is_prompt = false;
  for (const auto& p : *t["new_episode"].as_array()) is_prompt = is_prompt || p.value_or(std::string()) == plain.text;
  CHECK(is_prompt);
}

TEST_CASE("the same answer twice in a session never gets the identical line", "[language]") {
  Language lang;
  const std::string said = "I went hiking with my sister and it was lovely.";
  for (const char* action : {"summarise", "follow_up", "new_episode", "repair"}) {
    INFO(action);
    std::set<std::string> lines;
    for (int i = 0; i < 4; ++i) lines.insert(lang.say(action, said, "savouring", 3).text);
    CHECK(lines.size() == 4);
  }
  SECTION("lines in the request's history count as said") {
    Language fresh;
    const auto first = fresh.say("summarise", said, "savouring", 3, "P02");
    Language other;
    const auto u = other.generate({{"action", "summarise"},
                                   {"exercise", "savouring"},
                                   {"week", 1},
                                   {"turn", 3},
                                   {"coachee", "P02"},
                                   {"coachee_text", said},
                                   {"seed", 17},
                                   {"history", json::array({{{"role", "coach"}, {"text", first.text}}})}});
    CHECK(u.text != first.text);
  }
  SECTION("sessions are kept apart by coachee and week") {
    Language a, b;
    a.say("summarise", said, "savouring", 3, "P03", 1);
    CHECK(a.say("summarise", said, "savouring", 3, "P03", 2).text ==
          b.say("summarise", said, "savouring", 3, "P03", 2).text);
  }
}

TEST_CASE("the same seed and inputs give the same lines on two fresh nodes", "[language]") {
  const std::vector<std::pair<std::string, std::string>> script = {
      {"summarise", "I went to a concert with my colleagues, it was amazing."},
      {"follow_up", "I went to a concert with my colleagues, it was amazing."},
      {"new_episode", "We laughed a lot."},
      {"follow_up", "I cooked a big dinner for my parents."},
      {"summarise", "I was tired but I finished the painting."},
      {"repair", ""},
      {"new_episode", ""},
      {"follow_up", "Nothing much really."}};
  auto run = [&](int seed) {
    Language lang(json{{"seed", seed}});
    std::vector<std::string> lines;
    int turn = 0;
    for (const auto& [action, said] : script) lines.push_back(lang.say(action, said, "gratitude", ++turn).text);
    return lines;
  };
  const auto a = run(5);
  CHECK(a == run(5));
  CHECK(a != run(6));
}

TEST_CASE("new-episode prompts and repairs cycle through the exercise without repeats", "[language]") {
  Language lang;
  for (const char* exercise : {"savouring", "gratitude", "accomplishment", "optimism"}) {
    const toml::table t = toml::parse_file((kExercises / (std::string(exercise) + ".toml")).string());
    for (const char* action : {"new_episode", "repair"}) {
      INFO(exercise << " / " << action);
      std::set<std::string> prompts;
      for (const auto& p : *t[action].as_array()) prompts.insert(p.value_or(std::string()));
      std::vector<std::string> said;
      for (std::size_t i = 0; i < prompts.size() + 1; ++i) {
        const auto u = lang.say(action, "", exercise, static_cast<int>(i), "P09");
        CHECK(prompts.count(u.text) == 1);
        CHECK(u.meta.at("prompt_index").get<std::size_t>() < prompts.size());
        said.push_back(u.text);
      }
      CHECK(std::set<std::string>(said.begin(), said.end() - 1) == prompts);  // each once per round
      CHECK(said.back() != said[said.size() - 2]);                            // no repeat across rounds
      const auto expr = lang.say(action, "", exercise, 99, "P10");
      CHECK(expr.emotion == t["expression"][action]["emotion"].value_or(std::string()));
      CHECK(expr.gesture == t["expression"][action]["gesture"].value_or(std::string()));
    }
  }
}

TEST_CASE("placeholders are filled from the request", "[language]") {
  Language lang(json{{"exercises_dir", (kFixtures / "exercises").string()}});
  CHECK(lang.say("repair", "", "kindness").text == "Sorry, I got that wrong.");
  CHECK(lang.generate({{"action", "repair"}, {"exercise", "kindness"}, {"coachee", "P04"}, {"name", "Alex"}}).text ==
        "Sorry, Alex, I got that wrong.");
  CHECK(lang.generate({{"action", "closing"}, {"exercise", "kindness"}, {"next_exercise", "Gratitude"}}).text ==
        "Thank you. Next week we meet again for Gratitude.");
}

TEST_CASE("bad requests are refused naming what is wrong", "[language]") {
  Language lang;
  CHECK_THAT(lang.error_of({{"action", "dance"}, {"exercise", "savouring"}}), Contains("unknown action 'dance'"));
  CHECK_THAT(lang.error_of({{"action", "summarise"}, {"exercise", "kindness"}}),
             Contains("unknown exercise 'kindness'") && Contains("savouring"));
  CHECK_THAT(lang.error_of({{"exercise", "savouring"}}), Contains("'action'"));
  CHECK_THAT(lang.error_of({{"action", "summarise"}, {"exercise", "savouring"}, {"coachee_text", 4}}),
             Contains("'coachee_text'") && Contains("string"));
  CHECK_THAT(lang.error_of({{"action", "summarise"}, {"exercise", "savouring"}, {"turn", "three"}}),
             Contains("'turn'") && Contains("integer"));
}

// language.template copied into <prefix>/lib/vita/plugins, as `cmake --install` lays it out,
// loaded with the host's data folder for it: <prefix>/share/vita/language.template.
struct InstalledCopy {
  InstalledCopy() {
    const fs::path plugins = dir / "lib" / "vita" / "plugins";
    fs::create_directories(plugins);
    fs::copy_file(fs::path(VITA_PLUGIN_DIR) / "vita-language.template.so", plugins / "vita-language.template.so");
    lib = registry().load_file(plugins / "vita-language.template.so");
    params = {{"exercises_dir", kExercises.string()}};
    for (const auto& spec : lib->contract().params)
      if (!params.contains(spec.name) && !spec.required()) params[spec.name] = spec.default_value;
  }
  static vita::core::PluginRegistry& registry() {
    static vita::core::PluginRegistry r;  // outlives the library's nodes and their errors
    return r;
  }
  vita::test::TempDir dir;
  std::shared_ptr<const vita::core::PluginLibrary> lib;
  json params;
};

TEST_CASE("without a lexicon parameter the plugin reads the lexicon in its data folder", "[language]") {
  // A one-word lexicon shows which file was read.
  REQUIRE(fs::exists(library()->data_dir() / "afinn-165.json"));
  InstalledCopy copy;
  copy.dir.write("share/vita/language.template/afinn-165.json", "{\"hiking\": -2}");
  CHECK(copy.lib->data_dir() == fs::canonical(copy.dir.path()) / "share" / "vita" / "language.template");
  CHECK(copy.params["lexicon"] == "");
  auto node = copy.lib->create_node();
  node->configure(vita::Params(copy.params, copy.lib->data_dir()));
  vita::testing::RecordingContext ctx("language");
  vita::msg::Record r;
  r.fields = {{"action", "summarise"}, {"exercise", "savouring"}, {"coachee_text", "I went hiking, it was wonderful."}};
  const auto u = vita::msg::Utterance::from_message(node->on_request(ctx, "generate", r.to_message()));
  CHECK(u.meta.at("sentiment").at("score") == -2);  // AFINN-165 would say +4 ("wonderful")
  CHECK(u.meta.at("sentiment").at("scored") == 1);
}

TEST_CASE("a lexicon missing from the data folder is an error naming the path and the parameter", "[language]") {
  // No share/vita/language.template beside this copy: nothing else may stand in for it (the
  // source tree's npm package is not where an installed plugin looks).
  InstalledCopy copy;
  auto node = copy.lib->create_node();
  try {
    node->configure(vita::Params(copy.params, copy.lib->data_dir()));
    FAIL("configure accepted a missing lexicon");
  } catch (const vita::ConfigError& e) {
    CHECK(e.key() == "lexicon");
    CHECK_THAT(e.what(), Contains((copy.lib->data_dir() / "afinn-165.json").string()) && Contains("set lexicon"));
  }
}
