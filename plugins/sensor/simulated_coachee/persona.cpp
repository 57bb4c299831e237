#include "persona.hpp"

#include <vita/contract.hpp>

#include <toml++/toml.h>
#include <vita_toml_read/read.hpp>
#include <vita_toml_read/value.hpp>

#include <algorithm>

namespace vita::sim {
namespace {

namespace fs = std::filesystem;

const std::vector<std::string> kRequiredResponses = {"first_question", "summarise", "follow_up", "new_episode",
                                                     "repair"};
const std::vector<std::string> kScalarKeys = {"words_per_second", "robot_words_per_second", "valence_hz",
                                              "resting_valence",  "valence_noise",          "silence_s"};

// Thrown as a toml_read::ValueError (as the typed getters do); the loaders below make it a
// ConfigError naming the key.
[[noreturn]] void fail(const fs::path& file, const toml::node* at, const std::string& key, const std::string& what) {
  toml_read::fail(file.string(), at, key, what);
}

template <typename Read>
auto config_errors(Read&& read) {
  try {
    return read();
  } catch (const toml_read::ValueError& e) {
    throw ConfigError(e.place.key, e.what());
  }
}

toml::table parse(const fs::path& file) {
  try {
    return toml_read::parse_file(file);
  } catch (const toml_read::Error& e) {
    throw ConfigError("file", e.what());
  }
}

double number(const fs::path& file, const toml::node& n, const std::string& key, double lo, double hi) {
  return toml_read::expect_number(file.string(), n, key, lo, hi);
}

Normal normal(const fs::path& file, const toml::node& n, const std::string& key, double lo, double hi) {
  const toml::array* a = n.as_array();
  if (!a || a->size() != 2) fail(file, &n, key, "expected [mean, sd]");
  Normal d;
  d.mean = number(file, *a->get(0), key + "[0]", lo, hi);
  d.sd = number(file, *a->get(1), key + "[1]", 0, hi - lo);
  return d;
}

// The keys a persona shares with [defaults].
void read_scalar(const fs::path& file, const toml::node& n, const std::string& name, const std::string& key,
                 Persona& p) {
  if (name == "words_per_second") p.words_per_second = number(file, n, key, 0.5, 6);
  else if (name == "robot_words_per_second") p.robot_words_per_second = number(file, n, key, 0.5, 6);
  else if (name == "valence_hz") p.valence_hz = number(file, n, key, 0.1, 60);
  else if (name == "resting_valence") p.resting_valence = number(file, n, key, -1, 1);
  else if (name == "valence_noise") p.valence_noise = number(file, n, key, 0, 1);
  else if (name == "silence_s") p.silence_s = normal(file, n, key, 0, 60);
}

Response read_response(const fs::path& file, const toml::table& t, const std::string& key) {
  Response r;
  bool has_speech = false, has_valence = false;
  for (const auto& [k, v] : t) {
    const std::string name(k.str());
    const std::string sub = key + "." + name;
    if (name == "speech_s") r.speech_s = normal(file, v, sub, 0, 120), has_speech = true;
    else if (name == "valence") r.valence = normal(file, v, sub, -2, 2), has_valence = true;
    else if (name == "drift_speech_s") r.drift_speech_s = number(file, v, sub, -60, 60);
    else if (name == "drift_valence") r.drift_valence = number(file, v, sub, -2, 2);
    else if (name == "rupture_p") r.rupture_p = number(file, v, sub, 0, 1);
    else fail(file, &v, sub, "unknown key; expected speech_s, valence, drift_speech_s, drift_valence or rupture_p");
  }
  if (!has_speech) fail(file, &t, key + ".speech_s", "missing");
  if (!has_valence) fail(file, &t, key + ".valence", "missing");
  return r;
}

std::vector<std::string> strings(const fs::path& file, const toml::node& n, const std::string& key) {
  const toml::array& a = toml_read::expect_array(file.string(), n, key);
  std::vector<std::string> out;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const std::string item_key = key + "[" + std::to_string(i) + "]";
    const std::string& s = toml_read::expect_string(file.string(), *a.get(i), item_key);
    if (s.empty()) fail(file, a.get(i), item_key, "must not be empty");
    out.push_back(s);
  }
  return out;
}

std::map<std::string, Persona> read_personas(const fs::path& file) {
  const toml::table t = parse(file);
  Persona defaults;
  for (const auto& [k, v] : t) {
    const std::string name(k.str());
    if (name != "defaults" && name != "persona")
      fail(file, &v, name, "unknown table; expected [defaults] and [persona.<id>]");
  }
  if (const toml::table* d = t["defaults"].as_table()) {
    for (const auto& [k, v] : *d) {
      const std::string name(k.str());
      if (std::find(kScalarKeys.begin(), kScalarKeys.end(), name) == kScalarKeys.end())
        fail(file, &v, "defaults." + name, "unknown key");
      read_scalar(file, v, name, "defaults." + name, defaults);
    }
  }
  const toml::table* all = t["persona"].as_table();
  if (!all || all->empty()) fail(file, nullptr, "persona", "no [persona.<id>] tables");
  std::map<std::string, Persona> out;
  for (const auto& [id, node] : *all) {
    const std::string key = "persona." + std::string(id.str());
    const toml::table* pt = &toml_read::expect_table(file.string(), node, key);
    Persona p = defaults;
    p.id = std::string(id.str());
    for (const auto& [k, v] : *pt) {
      const std::string name(k.str());
      const std::string sub = key + "." + name;
      if (name == "description") {
        p.description = toml_read::expect_string(file.string(), v, sub);
      } else if (name == "pretraining") {
        p.pretraining = toml_read::expect_boolean(file.string(), v, sub);
      } else if (std::find(kScalarKeys.begin(), kScalarKeys.end(), name) != kScalarKeys.end()) {
        read_scalar(file, v, name, sub, p);
      } else if (v.is_table() && (name == "other" || std::find(kRequiredResponses.begin(), kRequiredResponses.end(),
                                                               name) != kRequiredResponses.end())) {
        p.responses[name] = read_response(file, *v.as_table(), sub);
      } else {
        fail(file, &v, sub,
             "unknown key; expected description, pretraining, a [defaults] key or a response table "
             "(first_question, summarise, follow_up, new_episode, repair, other)");
      }
    }
    for (const auto& r : kRequiredResponses)
      if (!p.responses.count(r)) fail(file, pt, key + "." + r, "missing response table");
    out.emplace(p.id, std::move(p));
  }
  return out;
}

SentenceBank read_sentence_bank(const fs::path& dir, const std::string& exercise) {
  SentenceBank bank;
  const fs::path file = dir / (exercise + ".toml");
  if (!fs::exists(file))
    throw ConfigError("answers_dir", file.string() + ": no sentence bank for exercise " + exercise);
  auto read_common = [&](const fs::path& f, const toml::table& t) {
    for (const auto& [k, v] : t) {
      const std::string name(k.str());
      if (name == "episode") continue;
      if (name == "filler") {
        for (auto& s : strings(f, v, name)) bank.filler.push_back(std::move(s));
      } else if (name == "openers") {
        const toml::table* o = v.as_table();
        if (!o) fail(f, &v, name, "expected a table of lists by line kind");
        for (const auto& [kind, list] : *o) {
          auto& dst = bank.openers[std::string(kind.str())];
          for (auto& s : strings(f, list, "openers." + std::string(kind.str()))) dst.push_back(std::move(s));
        }
      } else {
        fail(f, &v, name, "unknown key; expected [[episode]], filler or [openers]");
      }
    }
  };
  const fs::path common = dir / "common.toml";
  if (fs::exists(common)) {
    const toml::table c = parse(common);
    if (c.contains("episode")) fail(common, c.get("episode"), "episode", "episodes belong in the exercise's own file");
    read_common(common, c);
  }
  const toml::table t = parse(file);
  read_common(file, t);
  const toml::array* episodes = t["episode"].as_array();
  if (!episodes || episodes->empty()) fail(file, nullptr, "episode", "expected [[episode]] entries with sentences");
  for (std::size_t i = 0; i < episodes->size(); ++i) {
    const std::string key = "episode[" + std::to_string(i) + "]";
    const toml::table* e = episodes->get(i)->as_table();
    if (!e || !e->contains("sentences")) fail(file, episodes->get(i), key, "expected a table with sentences = [...]");
    auto s = strings(file, *e->get("sentences"), key + ".sentences");
    if (s.empty()) fail(file, e, key + ".sentences", "needs at least one sentence");
    bank.episodes.push_back(std::move(s));
  }
  if (bank.filler.empty()) fail(file, nullptr, "filler", "no filler sentences (in common.toml or the exercise's file)");
  return bank;
}

}  // namespace

std::map<std::string, Persona> load_personas(const fs::path& file) {
  return config_errors([&] { return read_personas(file); });
}

SentenceBank load_sentence_bank(const fs::path& dir, const std::string& exercise) {
  return config_errors([&] { return read_sentence_bank(dir, exercise); });
}

const Response& Persona::response(const std::string& kind) const {
  if (auto it = responses.find(kind); it != responses.end()) return it->second;
  if (auto it = responses.find("other"); it != responses.end()) return it->second;
  return responses.at("first_question");
}

std::size_t count_words(const std::string& text) {
  std::size_t n = 0;
  bool in_word = false;
  for (char c : text) {
    const bool space = c == ' ' || c == '\n' || c == '\t';
    if (!space && !in_word) ++n;
    in_word = !space;
  }
  return n;
}

std::string AnswerWriter::answer(const std::string& kind, std::size_t words, std::mt19937_64& rng) {
  const auto& episodes = bank_->episodes;
  if (told_.size() != episodes.size()) told_.assign(episodes.size(), false);
  if (kind == "first_question" || kind == "new_episode" || episode_ < 0) {
    std::vector<int> fresh;
    for (std::size_t i = 0; i < episodes.size(); ++i)
      if (!told_[i]) fresh.push_back(static_cast<int>(i));
    if (fresh.empty()) {  // every memory told: start over rather than go silent
      told_.assign(episodes.size(), false);
      for (std::size_t i = 0; i < episodes.size(); ++i) fresh.push_back(static_cast<int>(i));
    }
    episode_ = fresh[std::uniform_int_distribution<std::size_t>(0, fresh.size() - 1)(rng)];
    told_[static_cast<std::size_t>(episode_)] = true;
    next_sentence_ = 0;
  }
  std::string text;
  auto add = [&](const std::string& s) {
    if (!text.empty()) text += ' ';
    text += s;
  };
  if (auto it = bank_->openers.find(kind); it != bank_->openers.end() && !it->second.empty())
    add(it->second[std::uniform_int_distribution<std::size_t>(0, it->second.size() - 1)(rng)]);
  const auto& story = episodes[static_cast<std::size_t>(episode_)];
  // At least one sentence of content, then as many as the speaking time holds.
  do {
    if (next_sentence_ < story.size()) add(story[next_sentence_++]);
    else add(bank_->filler[filler_++ % bank_->filler.size()]);
  } while (count_words(text) < words);
  return text;
}

}  // namespace vita::sim
