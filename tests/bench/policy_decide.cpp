// Policy decision and online learning per turn, through the real policy.dqn plugin: the
// plugin library is loaded with the runtime's PluginRegistry, configured with its contract's
// defaults (as the host does), and `decide` is called with the request the session tree
// sends, in the order of whole weekly sessions. The bus is left out (bus_latency measures
// it). A breakdown of the adaptive turn into its parts uses the vita_dqn library the plugin
// is built on, with the same calls the plugin makes.
#include "../plugin/test_helpers.hpp"
#include "node_bench.hpp"

#include <vita/vita.hpp>
#include <vita_atomic_file/write.hpp>
#include <vita_dqn/model_file.hpp>

#include <cstdio>
#include <random>

namespace vita_bench {

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace dqn = vita::dqn;

// The states and rewards of one coachee's weekly session as utility.session computes them:
// the week's exercise one-hot, silence / 10, speech seconds, action counts from zero, rupture
// windows; the reward is the SD term of the next answer's speech (no camera).
struct Turn {
  std::vector<double> state;
  double speech_s = 0;
};

std::vector<Turn> session_turns(std::mt19937_64& rng, int week, int turns) {
  std::uniform_real_distribution<double> silence(0.0, 1.2), speech(1.0, 30.0);
  std::vector<Turn> out;
  std::vector<double> counts(3, 0.0);
  double elapsed = 0;
  for (int t = 0; t < turns; ++t) {
    Turn turn;
    turn.speech_s = speech(rng);
    turn.state.assign(11, 0.0);
    turn.state[static_cast<std::size_t>((week - 1) % 4)] = 1.0;
    turn.state[4] = silence(rng);
    turn.state[5] = turn.speech_s;
    for (int a = 0; a < 3; ++a) turn.state[6 + static_cast<std::size_t>(a)] = counts[static_cast<std::size_t>(a)];
    elapsed += turn.speech_s + 8.0;  // the answer and the coach's line
    turn.state[9] = std::floor(elapsed / 10.0) + 1;
    counts[static_cast<std::size_t>(t % 3)] += 1;
    out.push_back(std::move(turn));
  }
  return out;
}

double reward_of(const Turn& t) { return 20.0 * std::min(t.speech_s, 30.0) / 30.0 - 10.0; }

vita::Message decide_request(const std::string& coachee, int week, int turn, const std::vector<double>& state,
                             const json& reward, bool end) {
  vita::msg::Record r;
  r.fields = {{"coachee", coachee}, {"week", week},      {"turn", turn}, {"state", state},
              {"reward", reward},   {"forced", nullptr}, {"end", end}};
  return r.to_message();
}

json stats_json(std::vector<double>& samples) { return to_json(summarize(samples)); }

}  // namespace

json run_policy_decide(const Settings& settings) {
  const int coachees = settings.quick ? 1 : 12;
  const int weeks = settings.quick ? 2 : 4;
  const int turns = 8;  // the default study: the first answer and 7 decided turns
  const int frozen_calls = settings.quick ? 200 : 20000;

  ScratchDir scratch;
  // The generic model: the shape `vita train-policy` writes by default (11, 64, 64, 3).
  // Its weights do not change the cost of a decision, so a freshly initialised network does.
  const std::vector<int> layers = {11, 64, 64, 3};
  const fs::path generic = scratch.path() / "generic.json";
  dqn::save_model(generic, dqn::Agent(dqn::AgentConfig{}, layers, 7), {{"created_by", "vita_bench"}});
  const fs::path models = scratch.path() / "coachee-models";
  fs::create_directories(models);

  std::printf("\n== policy.dqn decide per turn (the plugin, %d coachee(s) x %d weekly sessions of %d answers) ==\n",
              coachees, weeks, turns);
  std::printf("  generic model %s (%.0f KiB), coachee models in %s\n", generic.string().c_str(),
              static_cast<double>(fs::file_size(generic)) / 1024.0, models.string().c_str());
  std::printf("  %-58s %6s %10s %10s %10s\n", "", "n", "p50 us", "p99 us", "max us");

  auto adaptive = configured_node(
      "policy.dqn", {{"mode", "adaptive"}, {"model", generic.string()}, {"coachee_models", models.string()}});
  vita::testing::RecordingContext ctx;
  std::mt19937_64 rng(11);
  std::vector<double> learned, first, end;
  for (int week = 1; week <= weeks; ++week) {
    for (int c = 0; c < coachees; ++c) {
      const std::string coachee = "B" + std::to_string(c + 1);
      const auto session = session_turns(rng, week, turns);
      for (int t = 0; t < turns; ++t) {
        const bool last = t == turns - 1;
        // The reward of the previous decision: how long this answer was; none before the first.
        const json reward = t == 0 ? json(nullptr) : json(reward_of(session[static_cast<std::size_t>(t)]));
        const auto req = decide_request(coachee, week, t, session[static_cast<std::size_t>(t)].state, reward, last);
        const auto t0 = Clock::now();
        const auto reply = adaptive->on_request(ctx, "decide", req);
        const double us = us_since(t0);
        if (reply.type != vita::msg::DialogueAction::type_name)
          throw std::runtime_error("decide replied " + reply.type);
        (t == 0 ? first : last ? end : learned).push_back(us);
      }
    }
  }
  const auto model_bytes = fs::file_size(models / "B1.json");
  json result;
  result["plugin"] = "policy.dqn, loaded from " VITA_BENCH_REAL_PLUGIN_DIR;
  result["layers"] = layers;
  result["coachees"] = coachees;
  result["weeks"] = weeks;
  result["turns_per_session"] = turns;
  result["coachee_model_bytes_at_end"] = model_bytes;
  result["models_dir"] = models.string();
  json& a = result["adaptive"];
  a["params"] = "defaults: dqn, updates_per_turn 4, batch 32, epsilon 0.3";
  a["rewarded_decision"] = stats_json(learned);
  a["first_decision_of_session"] = stats_json(first);
  a["end_of_session"] = stats_json(end);
  print_stats_row("adaptive, rewarded decision (forward + 4 steps + save)", a["rewarded_decision"]);
  print_stats_row("adaptive, first decision of a session (loads its model)", a["first_decision_of_session"]);
  print_stats_row("adaptive, end of session (4 steps + save, no choice)", a["end_of_session"]);
  std::printf("  (a coachee's model file, with Adam's state and %d weeks of replay: %.0f KiB)\n", weeks,
              static_cast<double>(model_bytes) / 1024.0);

  auto frozen = configured_node("policy.dqn", {{"mode", "frozen"}, {"model", generic.string()}});
  std::vector<double> frozen_us;
  frozen_us.reserve(static_cast<std::size_t>(frozen_calls));
  for (int i = 0; i < frozen_calls; ++i) {
    const auto session = session_turns(rng, 1 + i % 4, 1);
    const auto req = decide_request("G", 1, 0, session[0].state, reward_of(session[0]), false);
    const auto t0 = Clock::now();
    const auto reply = frozen->on_request(ctx, "decide", req);
    frozen_us.push_back(us_since(t0));
    if (reply.type != vita::msg::DialogueAction::type_name) throw std::runtime_error("decide replied " + reply.type);
  }
  result["frozen"]["decision"] = stats_json(frozen_us);
  print_stats_row("frozen, decision (forward pass, greedy)", result["frozen"]["decision"]);

  // The adaptive turn's parts, with the library calls the plugin makes, on a coachee model
  // as it is at the end of the run above.
  auto loaded = dqn::load_model(models / "B1.json", dqn::AgentConfig{}, true, 1);
  dqn::Agent& agent = loaded.agent;
  const int parts = settings.quick ? 20 : 300;
  std::vector<double> forward, steps, serialise, write;
  const dqn::Exploration exploration{};
  const auto states = session_turns(rng, 1, 8);
  const fs::path part_file = scratch.path() / "part.json";
  for (int i = 0; i < parts; ++i) {
    const auto& s = states[static_cast<std::size_t>(i % 8)].state;
    const Eigen::Map<const Eigen::VectorXd> x(s.data(), 11);
    auto t0 = Clock::now();
    const auto choice = agent.choose(x, exploration);
    forward.push_back(us_since(t0));
    t0 = Clock::now();
    agent.learn(4);
    steps.push_back(us_since(t0));
    t0 = Clock::now();
    const std::string text = dqn::model_to_json(agent, loaded.metadata).dump();
    serialise.push_back(us_since(t0));
    t0 = Clock::now();
    vita::atomic_file::write_file(part_file, text);
    write.push_back(us_since(t0));
    if (choice.index < 0) throw std::runtime_error("no action");
  }
  json& b = result["adaptive_breakdown"];
  b["replay_transitions"] = agent.replay().size();
  b["forward_and_choice"] = stats_json(forward);
  b["gradient_steps_4"] = stats_json(steps);
  b["model_to_json"] = stats_json(serialise);
  b["write_fsync_rename"] = stats_json(write);
  std::printf("  breakdown (vita_dqn library, replay of %zu transitions):\n", agent.replay().size());
  print_stats_row("  forward pass + epsilon-greedy choice", b["forward_and_choice"]);
  print_stats_row("  4 DQN minibatch steps (Adam)", b["gradient_steps_4"]);
  print_stats_row("  model to JSON text", b["model_to_json"]);
  print_stats_row("  write + fsync + rename + fsync dir", b["write_fsync_rename"]);
  return result;
}

}  // namespace vita_bench
