// sensor.simulated_coachee: a coachee for headless studies. It listens to the robot's lines
// (robot/spoken), and after each line that asks something it answers as its persona would:
// a speaking time and a facial-valence response drawn from the persona's distribution for
// that kind of line (with drift over weeks), text from the exercise's sentence bank, and
// now and then an interaction rupture. It publishes what the real sensors and detectors
// publish (text, end_of_turn, valence features, rupture events), so the session, the policy
// and the record cannot tell a simulated study from a typed one except by `measured`.
//
// Simulated time: a session of ten minutes runs in a fraction of a second, so every message
// is stamped on a simulated clock that starts where the session started (the stamp of
// utility.session's `started` event) and moves on only by the speaking and listening time
// simulated. How fast the host runs never changes a stamp, so a seed gives the same session
// on any machine, idle or busy. utility.session with clock = "inputs" measures the session on
// it.
#include "persona.hpp"

#include <vita/vita.hpp>

#include <toml++/toml.h>
#include <vita_toml_read/read.hpp>

#include <algorithm>
#include <cmath>
#include <random>

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The week's exercise from a study file ([study] weeks = [...]), as utility.session reads it.
std::string exercise_of_week(const fs::path& study, int week) {
  toml::table t;
  try {
    t = vita::toml_read::parse_file(study, "study file");
  } catch (const vita::toml_read::Error& e) {
    throw vita::ConfigError("study", e.what());
  }
  const toml::array* weeks = t["study"]["weeks"].as_array();
  if (!weeks || weeks->empty()) throw vita::ConfigError("study", study.string() + ": missing study.weeks");
  if (week < 1 || week > static_cast<int>(weeks->size()))
    throw vita::ConfigError("week", "parameter 'week': " + std::to_string(week) + " is not a week of " +
                                        study.string() + " (1.." + std::to_string(weeks->size()) + ")");
  const auto* id = weeks->get(static_cast<std::size_t>(week - 1))->as_string();
  if (!id) throw vita::ConfigError("study", study.string() + ": study.weeks must list exercise ids");
  return id->get();
}

class SimulatedCoachee final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("sensor.simulated_coachee", vita::Kind::sensor,
                     "A simulated coachee: answers the robot as a persona would, on a simulated clock");
    c.version = "0.1.0";
    c.input("spoken", "event", "The robot finished a line (actuator events with data {text, kind})");
    c.input("session", "event",
            "utility.session's `started` event: the simulated clock starts at its stamp; lines that come before it "
            "are answered once it has come");
    c.output("text", "text", "The answer as a final transcript");
    c.output("end_of_turn", "event", "label end_of_turn, data {text, speech_s, silence_s, measured: \"simulated\"}");
    c.output("valence", "features", "Facial valence samples (one feature named \"valence\", -1..1)");
    c.output("rupture", "event", "label rupture, when an answer shows an interaction rupture");
    c.param("personas", vita::ParamType::path, "Personas file (configs/simulation/personas.toml)").def(nullptr);
    c.param("persona", vita::ParamType::string, "The id of this coachee's persona in that file").def(nullptr);
    c.param("answers_dir", vita::ParamType::path, "Sentence banks, <exercise>.toml and common.toml").def(nullptr);
    c.param("study", vita::ParamType::path, "The study file: the week's exercise picks the sentence bank").def(nullptr);
    c.param("week", vita::ParamType::integer, "The study week (drift and exercise)").def(1).at_least(1);
    c.param("seed", vita::ParamType::integer, "Seeds every draw; the same seed gives the same answers").def(1);
    c.param("answer_kinds", vita::ParamType::string_list, "Kinds of robot line that get an answer")
        .def(json::array({"first_question", "summarise", "follow_up", "new_episode", "repair", "safe"}));
    return c;
  }

  void configure(const vita::Params& p) override {
    const auto personas = vita::sim::load_personas(p.get<std::string>("personas"));
    const auto id = p.get<std::string>("persona");
    const auto it = personas.find(id);
    if (it == personas.end()) {
      std::string known;
      for (const auto& [name, persona] : personas) known += (known.empty() ? "" : ", ") + name;
      throw vita::ConfigError("persona", "parameter 'persona': no persona \"" + id + "\" in " +
                                             p.get<std::string>("personas") + " (it has " + known + ")");
    }
    persona_ = it->second;
    week_ = static_cast<int>(p.get<std::int64_t>("week"));
    bank_ = vita::sim::load_sentence_bank(p.get<std::string>("answers_dir"),
                                          exercise_of_week(p.get<std::string>("study"), week_));
    rng_.seed(static_cast<std::uint64_t>(p.get<std::int64_t>("seed")));
    // Samples fall halfway between whole periods, never on a boundary such as the end of
    // the 60 s valence baseline or of a 10 s rupture window, where the rounding of a
    // nanosecond could decide on which side they are.
    phase_s_ = 0.5 / persona_.valence_hz;
    answer_kinds_ = p.get<std::vector<std::string>>("answer_kinds");
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto event = vita::msg::Event::from_message(in.message);
    if (in.port == "session") {
      if (event.label != "session_started" || clock_started_) return;
      origin_ns_ = in.message.header.steady_ns;
      clock_started_ = true;
      for (const auto& line : early_lines_) answer(ctx, line);
      early_lines_.clear();
      return;
    }
    if (event.label != "spoken") return;
    // The two inputs are separate queues, so the robot's first line may be delivered before
    // the session's start although it was sent after it: it waits, rather than starting the
    // clock at whatever moment it was handled.
    if (!clock_started_) {
      early_lines_.push_back(event);
      return;
    }
    answer(ctx, event);
  }

 private:
  // Listens to one line of the robot and, if it asks something, answers it.
  void answer(vita::Context& ctx, const vita::msg::Event& spoken) {
    const std::string text = spoken.data.value("text", std::string());
    const std::string kind = spoken.data.value("kind", std::string());

    // Listening to the line: the face rests.
    const double line_s = static_cast<double>(vita::sim::count_words(text)) / persona_.robot_words_per_second;
    sample_valence(ctx, line_s, persona_.resting_valence);
    if (std::find(answer_kinds_.begin(), answer_kinds_.end(), kind) == answer_kinds_.end()) return;

    const auto& r = persona_.response(kind);
    const double weeks_on = week_ - 1;
    const double silence_s = std::clamp(draw(persona_.silence_s.mean, persona_.silence_s.sd), 0.2, 60.0);
    const double speech_s = std::clamp(draw(r.speech_s.mean + r.drift_speech_s * weeks_on, r.speech_s.sd), 0.5, 120.0);
    const double response = draw(r.valence.mean + r.drift_valence * weeks_on, r.valence.sd);
    const bool rupture = std::bernoulli_distribution(r.rupture_p)(rng_);
    const auto words = static_cast<std::size_t>(std::lround(speech_s * persona_.words_per_second));
    const std::string answer = writer_.answer(kind, std::max<std::size_t>(words, 1), rng_);

    // The face reacts from the end of the line on; a rupture shows halfway into the answer.
    const std::int64_t answer_start = now_ns();
    sample_valence(ctx, silence_s + speech_s, persona_.resting_valence + response);
    if (rupture) {
      vita::msg::Event e;
      e.label = "rupture";
      e.probability = 1.0;
      e.data = {{"source", "simulated"}, {"persona", persona_.id}};
      e.header.steady_ns = answer_start + seconds_ns(silence_s + speech_s / 2);
      e.header.wall_ns = wall_at(e.header.steady_ns);
      ctx.publish("rupture", e.to_message());
    }
    const std::int64_t t_end = now_ns();
    vita::msg::Text t;
    t.text = answer;
    t.start_ns = answer_start + seconds_ns(silence_s);
    t.end_ns = t_end;
    stamp(t.header, t_end);
    ctx.publish("text", t.to_message());
    vita::msg::Event eot;
    eot.label = "end_of_turn";
    eot.data = {{"text", answer},          {"speech_s", speech_s},   {"silence_s", silence_s},
                {"measured", "simulated"}, {"persona", persona_.id}, {"responded_to", kind}};
    stamp(eot.header, t_end);
    ctx.publish("end_of_turn", eot.to_message());
  }

  static std::int64_t seconds_ns(double s) { return static_cast<std::int64_t>(std::llround(s * 1e9)); }

  // The simulated clock: the session's start plus the simulated time since.
  std::int64_t now_ns() const { return origin_ns_ + offset_ns_; }
  std::int64_t wall_at(std::int64_t steady) const { return vita::wall_now_ns() + (steady - vita::steady_now_ns()); }
  void stamp(vita::Header& h, std::int64_t steady) const {
    h.steady_ns = steady;
    h.wall_ns = wall_at(steady);
  }

  double draw(double mean, double sd) { return sd > 0 ? std::normal_distribution<double>(mean, sd)(rng_) : mean; }

  // Valence samples at the persona's rate over the next `seconds` of simulated time, then
  // the clock moves on by that much.
  void sample_valence(vita::Context& ctx, double seconds, double mean) {
    const std::int64_t start = now_ns();
    const double period = 1.0 / persona_.valence_hz;
    double t = phase_s_;
    for (; t < seconds; t += period) {
      vita::msg::FeatureVector f;
      f.names = {"valence"};
      f.values = Eigen::VectorXd::Constant(1, std::clamp(draw(mean, persona_.valence_noise), -1.0, 1.0));
      stamp(f.header, start + seconds_ns(t));
      ctx.publish("valence", f.to_message());
    }
    phase_s_ = t - seconds;  // where the next sample falls in the next interval
    offset_ns_ += seconds_ns(seconds);
  }

  vita::sim::Persona persona_;
  vita::sim::SentenceBank bank_;
  vita::sim::AnswerWriter writer_{bank_};
  std::vector<std::string> answer_kinds_;
  int week_ = 1;
  std::mt19937_64 rng_;
  std::int64_t origin_ns_ = 0;
  bool clock_started_ = false;
  std::vector<vita::msg::Event> early_lines_;  // spoken before the session's start was delivered
  std::int64_t offset_ns_ = 0;
  double phase_s_ = 0;
};

}  // namespace

VITA_PLUGIN(SimulatedCoachee)
