// Line generation per turn by language.template, the real plugin with the shipped exercise
// files and its bundled AFINN-165 lexicon: `generate` as the session tree calls it, one
// weekly session after another, the dialogue history growing as in a session.
#include "../plugin/test_helpers.hpp"
#include "node_bench.hpp"

#include <vita/vita.hpp>

#include <cstdio>

namespace vita_bench {

namespace {

using nlohmann::json;

const std::vector<std::string> kExercises = {"savouring", "gratitude", "accomplishment", "optimism"};
const std::vector<std::string> kActions = {"summarise", "follow_up", "new_episode", "repair"};

// Answers as coachees give them: short and long, glad and troubled, with the fillers of speech.
const std::vector<std::string> kAnswers = {
    "I went for a long walk by the river with my sister on Sunday.",
    "Um, well, I think the best part was the coffee with my colleague Anna on Monday morning, we laughed a lot.",
    "Mm.",
    "Not much, honestly. I was tired all week and didn't really enjoy anything.",
    "My neighbour helped me carry the shopping up the stairs when the lift was broken, and she asked how my son "
    "was doing at his new school, which I really appreciated because nobody else did.",
    "I finished the report on time and my boss thanked me in front of the whole team.",
    "I'm proud of it.",
    "When the course I wanted was cancelled I was upset at first, but then I found a better one closer to home.",
    "Let me see... I baked bread with my son on Saturday and the whole flat smelled wonderful.",
    "I don't know. Nothing special, it was not a bad week, just ordinary.",
    "We sat in the garden in the evening and watched the swallows, it was so calm and beautiful.",
    "My grandmother called me for my birthday, she is ninety and still remembers everything.",
    "I painted the kitchen myself, it took three weekends but I did it.",
    "The train was late so I missed the meeting, which was annoying, but I had a quiet hour to read.",
    "Yes.",
    "I helped a tourist find the museum and she was so grateful that she hugged me.",
};

vita::Message generate_request(const std::string& action, const std::string& exercise, const std::string& coachee,
                               int week, int turn, const std::string& text, const json& history) {
  vita::msg::Record r;
  r.fields = {{"action", action},   {"exercise", exercise}, {"week", week},       {"turn", turn},
              {"coachee", coachee}, {"coachee_text", text}, {"history", history}, {"seed", turn}};
  return r.to_message();
}

}  // namespace

json run_template_generate(const Settings& settings) {
  const int sessions = settings.quick ? 2 : 60;  // per action
  const int turns = 8;
  auto node = configured_node("language.template", {{"exercises_dir", VITA_BENCH_SOURCE_DIR "/configs/exercises"}});
  vita::testing::RecordingContext ctx;

  std::printf("\n== language.template generate per line (the plugin, %d sessions of %d answers per action) ==\n",
              sessions, turns);
  std::printf("  %-58s %6s %10s %10s %10s\n", "", "n", "p50 us", "p99 us", "max us");
  json result;
  result["plugin"] = "language.template, loaded from " VITA_BENCH_REAL_PLUGIN_DIR;
  result["answers"] = kAnswers.size();
  std::vector<double> every;
  std::size_t answer = 0;
  for (const auto& action : kActions) {
    std::vector<double> samples;
    std::size_t chars = 0;
    for (int s = 0; s < sessions; ++s) {
      // Each action has sessions of its own, so every line is drawn from a session's memory
      // as full as that of a real session at the same turn.
      const std::string coachee = action + "-" + std::to_string(s);
      const int week = 1 + s % 4;
      json history = json::array();
      for (int t = 0; t < turns; ++t) {
        const std::string& text = kAnswers[answer++ % kAnswers.size()];
        history.push_back({{"role", "coachee"}, {"text", text}});
        const auto req =
            generate_request(action, kExercises[static_cast<std::size_t>(week - 1)], coachee, week, t, text, history);
        const auto t0 = std::chrono::steady_clock::now();
        const auto reply = node->on_request(ctx, "generate", req);
        const double us = us_since(t0);
        const auto line = vita::msg::Utterance::from_message(reply);
        if (line.text.empty()) throw std::runtime_error("language.template wrote an empty " + action + " line");
        chars += line.text.size();
        history.push_back({{"role", "coach"}, {"text", line.text}});
        samples.push_back(us);
        every.push_back(us);
      }
    }
    json& r = result["actions"][action];
    r["mean_line_chars"] = static_cast<double>(chars) / static_cast<double>(samples.size());
    r.update(to_json(summarize(samples)));
    print_stats_row(action.c_str(), r);
  }
  result["all"] = to_json(summarize(every));
  print_stats_row("every action", result["all"]);
  return result;
}

}  // namespace vita_bench
