// language.template: the offline language back-end. Lines are built from the coachee's own
// words (summaries turn them to the second person, follow-ups pick up a person, place,
// activity or feeling they named), from the exercise file's scripted prompts, and from an
// acknowledgement chosen by the AFINN-165 valence of the answer. Deterministic for a seed,
// and never the same line twice in a session while another variant is left.
#include "phrases.hpp"
#include "text.hpp"

#include <vita/vita.hpp>
#include <vita_exercise/answer.hpp>
#include <vita_exercise/exercise.hpp>

#include <chrono>
#include <cstdint>
#include <set>

namespace {

namespace fs = std::filesystem;
using vita_template::Lines;

// splitmix64: small, fast and the same on every platform (std distributions are not).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  std::size_t below(std::size_t n) { return n ? static_cast<std::size_t>(next() % n) : 0; }
  template <typename T>
  void shuffle(std::vector<T>& v) {
    for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[below(i)]);
  }

 private:
  std::uint64_t state_;
};

std::uint64_t fnv1a(std::string_view s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

std::uint64_t mix(std::initializer_list<std::uint64_t> parts) {
  std::uint64_t h = 0x243F6A8885A308D3ull;
  for (auto p : parts) h = Rng(h ^ p).next();
  return h;
}

std::string replace_all(std::string s, std::string_view key, std::string_view value) {
  for (std::size_t pos = 0; (pos = s.find(key, pos)) != std::string::npos; pos += value.size())
    s.replace(pos, key.size(), value);
  return s;
}

constexpr std::array<std::string_view, 5> kSlotTypes = {"person", "place", "activity", "feeling_positive",
                                                        "feeling_negative"};

std::string joined(auto const& items) {
  std::string s;
  for (const auto& i : items) s += (s.empty() ? "" : ", ") + std::string(i);
  return s;
}

// A prompt list said in a shuffled order, every prompt once before any is said again.
struct Cycle {
  std::vector<std::size_t> order;
  std::size_t pos = 0;
  std::size_t rounds = 0;

  std::size_t next(std::size_t n, std::uint64_t seed) {
    if (order.size() != n || pos >= order.size()) {
      const std::size_t last = order.empty() || pos == 0 ? n : order[pos - 1];
      order.resize(n);
      for (std::size_t i = 0; i < n; ++i) order[i] = i;
      Rng rng(mix({seed, rounds++}));
      rng.shuffle(order);
      if (n > 1 && order.front() == last) std::swap(order[0], order[1]);  // no repeat across rounds
      pos = 0;
    }
    return order[pos++];
  }
};

struct Session {
  std::uint64_t seed = 0;
  std::set<std::string> said;
  std::map<std::string, Cycle> episodes, repairs;  // by exercise
  std::map<std::string, int> slot_uses;
  std::set<std::string> slot_values;
};

class TemplateLanguage final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("language.template", vita::Kind::language,
                     "Offline coach lines from the coachee's own words, the exercise's prompts and AFINN-165 valence");
    c.version = "0.1.0";
    c.offer("generate", "record", "utterance",
            "A line for summarise, follow_up, new_episode or repair (and the exercise's scripted "
            "introduction, explanation, first_question, closing); see docs/session-protocol.md")
        .accepting("fields.action", vita::exercise::generated_kinds());
    c.param("exercises_dir", vita::ParamType::path, "Directory of the exercise files <id>.toml");
    c.param("lexicon", vita::ParamType::path,
            "AFINN-style JSON of word -> valence; empty: afinn-165.json in the plugin's data folder "
            "(share/vita/language.template)")
        .def("");
    c.param("seed", vita::ParamType::integer, "Mixed with each request's seed and turn; same seed, same lines").def(0);
    c.param("max_summary_words", vita::ParamType::integer, "Longest clause a summary repeats").def(18).range(5, 60);
    c.param("max_answer_bytes", vita::ParamType::integer,
            "How much of the coachee's answer a line is made from (a pasted text beyond it is read up to here, "
            "with a warning; the session record keeps it whole); 0 reads all of it")
        .def(static_cast<std::int64_t>(vita::exercise::kMaxAnswerBytes))
        .at_least(0);
    c.param("acknowledge", vita::ParamType::boolean,
            "Start summaries, follow-ups and new-episode prompts with an acknowledgement fitting the answer's valence")
        .def(true);
    return c;
  }

  void configure(const vita::Params& p) override {
    exercises_dir_ = p.get<std::string>("exercises_dir");
    if (exercises_dir_.empty()) throw vita::ConfigError("exercises_dir", "exercises_dir must be set");
    try {
      exercises_ = vita::exercise::load_exercises(exercises_dir_);
    } catch (const vita::exercise::ExerciseError& e) {
      throw vita::ConfigError("exercises_dir", e.what());
    }
    fs::path lexicon = p.get<std::string>("lexicon");
    if (lexicon.empty()) {
      // The host's data folder only: a path into the source tree would break once installed.
      lexicon = p.data_dir() / "afinn-165.json";
      std::error_code ec;
      if (p.data_dir().empty() || !fs::is_regular_file(lexicon, ec))
        throw vita::ConfigError(
            "lexicon",
            "the bundled AFINN-165 lexicon is missing (looked for " +
                (p.data_dir().empty() ? std::string("it, but the host gave no data folder") : lexicon.string()) +
                "; a build copies it there from npm: `npm ci` in plugins/language/template); "
                "set lexicon to an AFINN-style JSON file");
    }
    try {
      lexicon_ = vita_template::Lexicon::load(lexicon);
    } catch (const std::exception& e) {
      throw vita::ConfigError("lexicon", e.what());
    }
    lexicon_path_ = lexicon;
    seed_ = p.get<std::int64_t>("seed");
    max_words_ = p.get<std::size_t>("max_summary_words");
    acknowledge_ = p.get<bool>("acknowledge");
    max_answer_bytes_ = p.get<std::size_t>("max_answer_bytes");
  }

  void start(vita::Context& ctx) override {
    ctx.log().info("{} exercise(s) from {}; lexicon {} ({} entries)", exercises_.size(), exercises_dir_.string(),
                   lexicon_path_.string(), lexicon_.size());
  }

  vita::Message on_request(vita::Context& ctx, std::string_view service, const vita::Message& request) override {
    const auto t0 = std::chrono::steady_clock::now();
    if (service != "generate") throw std::runtime_error("unknown service '" + std::string(service) + "'");
    const nlohmann::json& request_body = request.body.json();
    if (request.type == "record" && request_body.is_object() && !request_body.contains("fields") &&
        !request_body.empty()) {
      std::vector<std::string> keys;
      for (const auto& [k, v] : request_body.items()) keys.push_back(k);
      throw std::runtime_error("generate: a record request carries its values in body.fields, got body keys: " +
                               joined(keys));
    }
    Request r = parse(vita::msg::Record::from_message(request).fields);
    // A summary of a few words and the sentiment of its acknowledgement need the start of a
    // pasted text, not all of it: reading a megabyte took a second.
    const std::size_t answer_length = r.coachee_text.size();
    r.coachee_text.resize(vita::exercise::answer_prefix(r.coachee_text, max_answer_bytes_));
    if (r.coachee_text.size() < answer_length)
      ctx.log().warn("{}",
                     vita::exercise::answer_cut_warning(r.action + " for turn " + std::to_string(r.turn),
                                                        r.coachee_text.size(), answer_length, "max_answer_bytes"));

    auto ex_it = exercises_.find(r.exercise);
    if (ex_it == exercises_.end()) {
      std::vector<std::string> ids;
      for (const auto& [id, e] : exercises_) ids.push_back(id);
      throw std::runtime_error("generate: unknown exercise '" + r.exercise + "' (exercises in " +
                               exercises_dir_.string() + ": " + joined(ids) + ")");
    }
    const auto& ex = ex_it->second;

    const std::string key = r.coachee + "/" + std::to_string(r.week);
    auto [sit, fresh] = sessions_.try_emplace(key);
    Session& session = sit->second;
    if (fresh) session.seed = mix({static_cast<std::uint64_t>(seed_), static_cast<std::uint64_t>(r.seed), fnv1a(key)});
    Rng rng(mix({session.seed, static_cast<std::uint64_t>(r.seed), static_cast<std::uint64_t>(r.turn), fnv1a(r.action),
                 fnv1a(r.coachee_text), session.said.size()}));

    const auto sentiment = lexicon_.score(r.coachee_text);
    nlohmann::json meta = {{"backend", "template"}, {"kind", r.action}, {"exercise", ex.id}};
    if (r.coachee_text.size() < answer_length)
      meta["answer_read"] = {{"bytes", r.coachee_text.size()}, {"of", answer_length}};
    meta["sentiment"] = {
        {"score", sentiment.score},   {"mean", sentiment.mean},         {"comparative", sentiment.comparative},
        {"scored", sentiment.scored}, {"valence", sentiment.valence()}, {"sign", sentiment.sign()}};

    std::set<std::string> avoid = session.said;
    avoid.insert(r.coach_history.begin(), r.coach_history.end());
    const bool has_text = !vita_template::tokens(r.coachee_text).empty();
    const Lines no_ack = {""};
    const Lines& acks =
        acknowledge_ && has_text ? vita_template::acknowledgements(sentiment.valence(), sentiment.strong()) : no_ack;

    std::string line;
    if (r.action == "summarise") {
      const std::string clause = vita_template::salient_clause(r.coachee_text, max_words_);
      const auto clause_sentiment = lexicon_.score(clause);
      // The summary repeats the clause, so the acknowledgement must not contradict it: a
      // good answer whose salient clause is bad news gets a neutral one.
      const bool mixed = clause_sentiment.sign() * sentiment.sign() < 0 ||
                         (sentiment.sign() > 0 && clause_sentiment.sign() == 0 && clause_sentiment.negations > 0);
      const Lines& summary_acks =
          mixed && acknowledge_ && has_text ? vita_template::acknowledgements("neutral", false) : acks;
      Lines bodies;
      if (clause.empty()) {
        bodies = vita_template::empty_summaries();
      } else {
        const std::string turned = vita_template::lower_first(vita_template::turn_person(clause));
        meta["clause"] = turned;
        const bool tie_ok = sentiment.sign() > 0 && clause_sentiment.sign() >= 0 && clause_sentiment.negations == 0;
        for (const auto& frame : vita_template::summary_frames()) {
          const std::string body = replace_all(frame, "{clause}", turned);
          bodies.push_back(body);
          // A tie ("That's something to be grateful for.") only after good news, and never
          // after a clause that is itself bad news ("you didn't get the job").
          if (tie_ok)
            for (const auto& tie : vita_template::summary_ties(ex.id)) bodies.push_back(body + " " + tie);
        }
      }
      line = pick(combine(summary_acks, bodies), avoid, rng);
    } else if (r.action == "follow_up") {
      line = pick(combine(acks, follow_up_questions(ex.id, r.coachee_text, session, rng, meta)), avoid, rng);
    } else if (r.action == "new_episode") {
      const std::size_t i =
          session.episodes[ex.id].next(ex.new_episode.size(), mix({session.seed, fnv1a("new_episode"), fnv1a(ex.id)}));
      meta["prompt_index"] = i;
      line = pick(combine(acks, {ex.new_episode[i]}), avoid, rng);
    } else if (r.action == "repair") {
      const std::size_t i =
          session.repairs[ex.id].next(ex.repair.size(), mix({session.seed, fnv1a("repair"), fnv1a(ex.id)}));
      meta["prompt_index"] = i;
      line = ex.repair[i];
    } else {
      line = ex.scripted(r.action);
    }

    vita::msg::Utterance u;
    u.text = vita::exercise::fill_placeholders(line, r.name,
                                               vita::exercise::next_exercise_name(exercises_, ex.id, r.next_exercise));
    session.said.insert(line);
    session.said.insert(u.text);  // history holds lines as said, placeholders filled
    const auto& expr = ex.expression_for(r.action);
    u.emotion = expr.emotion;
    u.gesture = expr.gesture;
    meta["latency_ms"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    u.meta = std::move(meta);
    return u.to_message();
  }

 private:
  struct Request {
    std::string action, exercise, coachee_text, coachee, name, next_exercise;
    std::int64_t week = 0, turn = 0, seed = 0;
    std::vector<std::string> coach_history;
  };

  static Request parse(const nlohmann::json& f) {
    if (!f.is_object()) throw std::runtime_error("generate: the request's fields must be an object");
    auto str = [&](const char* key, bool required) -> std::string {
      if (!f.contains(key) || f[key].is_null()) {
        if (required) throw std::runtime_error(std::string("generate: the request has no '") + key + "' (a string)");
        return "";
      }
      if (!f[key].is_string())
        throw std::runtime_error(std::string("generate: field '") + key + "' must be a string, got " +
                                 f[key].type_name());
      return f[key].get<std::string>();
    };
    auto integer = [&](const char* key) -> std::int64_t {
      if (!f.contains(key) || f[key].is_null()) return 0;
      if (!f[key].is_number_integer())
        throw std::runtime_error(std::string("generate: field '") + key + "' must be an integer, got " +
                                 f[key].type_name());
      return f[key].get<std::int64_t>();
    };
    Request r;
    r.action = str("action", true);
    if (const auto kinds = vita::exercise::generated_kinds();
        std::find(kinds.begin(), kinds.end(), r.action) == kinds.end())
      throw std::runtime_error("generate: unknown action '" + r.action + "' (actions: " + joined(kinds) + ")");
    r.exercise = str("exercise", true);
    r.coachee_text = str("coachee_text", false);
    r.coachee = str("coachee", false);
    r.name = str("name", false);
    r.next_exercise = str("next_exercise", false);
    r.week = integer("week");
    r.turn = integer("turn");
    r.seed = integer("seed");
    if (f.contains("history") && !f["history"].is_null()) {
      if (!f["history"].is_array())
        throw std::runtime_error(std::string("generate: field 'history' must be an array, got ") +
                                 f["history"].type_name());
      for (const auto& h : f["history"]) {
        if (h.is_object() && h.value("role", "") == "coach" && h.contains("text") && h["text"].is_string())
          r.coach_history.push_back(h["text"].get<std::string>());
      }
    }
    return r;
  }

  static Lines combine(const Lines& acks, const Lines& bodies) {
    Lines out;
    for (const auto& a : acks)
      for (const auto& b : bodies) out.push_back(a.empty() ? b : a + " " + b);
    return out;
  }

  // A random variant not said yet in this session; when all have been, any variant.
  static std::string pick(Lines candidates, const std::set<std::string>& avoid, Rng& rng) {
    if (candidates.empty()) return "";
    rng.shuffle(candidates);
    for (const auto& c : candidates)
      if (!avoid.count(c)) return c;
    return candidates.front();
  }

  Lines follow_up_questions(const std::string& exercise, const std::string& text, Session& session, Rng& rng,
                            nlohmann::json& meta) const {
    const auto slots = vita_template::find_slots(text, lexicon_);
    const std::map<std::string, const std::vector<std::string>*> found = {
        {"person", &slots.people},
        {"place", &slots.places},
        {"activity", &slots.activities},
        {"feeling_positive", &slots.feelings_positive},
        {"feeling_negative", &slots.feelings_negative}};
    // The least used kind of slot first, so a session's questions turn to different things.
    std::vector<std::string> kinds;
    for (auto k : kSlotTypes)
      if (!found.at(std::string(k))->empty()) kinds.emplace_back(k);
    rng.shuffle(kinds);
    std::stable_sort(kinds.begin(), kinds.end(),
                     [&](const auto& a, const auto& b) { return session.slot_uses[a] < session.slot_uses[b]; });
    if (kinds.empty()) {
      meta["slot"] = {{"type", "generic"}, {"value", nullptr}};
      return vita_template::follow_ups(exercise, "generic");
    }
    const std::string kind = kinds.front();
    const auto& values = *found.at(kind);
    std::size_t vi = 0;
    while (vi < values.size() && session.slot_values.count(kind + ":" + values[vi])) ++vi;
    if (vi == values.size()) vi = 0;
    const std::string& value = values[vi];
    ++session.slot_uses[kind];
    session.slot_values.insert(kind + ":" + value);
    meta["slot"] = {{"type", kind}, {"value", value}};

    std::string place_at;
    if (kind == "place") {
      for (std::size_t i = 0; i < slots.places.size(); ++i)
        if (slots.places[i] == value) place_at = slots.places_at[i];
    }
    Lines out;
    for (auto q : vita_template::follow_ups(exercise, kind)) {
      q = replace_all(q, "{person}", value);
      q = replace_all(q, "{place_at}", place_at);
      q = replace_all(q, "{place}", value);
      q = replace_all(q, "{activity}", value);
      q = replace_all(q, "{feeling}", value);
      out.push_back(q);
    }
    return out;
  }

  fs::path exercises_dir_;
  fs::path lexicon_path_;
  vita::exercise::Exercises exercises_;
  vita_template::Lexicon lexicon_;
  std::int64_t seed_ = 0;
  std::size_t max_words_ = 18;
  std::size_t max_answer_bytes_ = vita::exercise::kMaxAnswerBytes;
  bool acknowledge_ = true;
  std::map<std::string, Session> sessions_;
};

}  // namespace

VITA_PLUGIN(TemplateLanguage)
