// `vita train-policy`: offline (batch) training of the dialogue policy's Q-network from
// logged transitions; writes the model file policy.dqn loads.
#include "common.hpp"

#include <vita_dqn/agent.hpp>
#include <vita_dqn/model_file.hpp>
#include <vita_dqn/transitions.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <numeric>

namespace vita::cli {
namespace {

namespace dqn = vita::dqn;
namespace fs = std::filesystem;

const char* kTrainPolicyHelp = R"(vita train-policy DATA --out MODEL [options]

Trains the dialogue policy's Q-network offline from logged transitions and writes MODEL, a
vita-dqn model file (docs/policy-model-format.md) for policy.dqn's `model` parameter.

DATA is one of:
  - session records as utility.session writes them (vita run, vita simulate): a records
    root (every records/<coachee>/week*/ below it), one session record directory
    (session.json + turns.jsonl), or one turns.jsonl. Consecutive turns of a session become
    the transitions (state, action, reward of the next turn, next state); the last one is
    terminal when the session reached its last answer. Sessions cut short (end of input,
    flagged input, stopped, killed) keep their transitions, none terminal; a record without
    an end reason (killed) counts as "interrupted", and a last line a crash cut off is left
    out with a warning. Forced repairs and turns without a decision give no transition.
    Sessions are never paired together.
  - a CSV file with the header s0..s10,action,reward,n0..n10,done (state, action index
    0-2, reward, next state, done as 0/1);
  - JSON lines of explicit transitions: state, action, reward, next_state, done per line
    (lines of another "type" are skipped, and so are forced repairs).
The state size is taken from the data; policy.dqn needs 11. 11-value states are clipped to
the dialogue state's bounds when read (how many is printed), and MODEL records the range of
states it was trained from, which policy.dqn clips its inputs to. See
docs/policy-model-format.md ("Training data") for the rules.

Options:
  --algo dqn|ddqn|nfq   learning rule (default dqn); nfq = fitted Q iteration with Rprop
  --out MODEL           the model file to write (atomically); required
  --epochs N            passes over the training split (nfq: Q iterations); default 100
  --hidden 64,64        hidden layer sizes (ReLU); default 64,64
  --seed N              initial weights, shuffling and the split; default 1
  --holdout F           fraction of transitions held out for the TD error, 0..0.9; default 0.2
  --gamma G             discount factor, default 0.9
  --lr X                Adam learning rate (dqn, ddqn), default 0.001
  --batch N             minibatch size (dqn, ddqn), default 32
  --target-update N     copy to the target network every N steps (dqn, ddqn), default 50
  --nfq-epochs N        nfq: at most N Rprop epochs per Q iteration, default 200
  --quiet               no per-epoch progress

Prints the training loss per epoch and, at the end, the held-out TD error: the mean Huber
loss and the mean squared Bellman residual r + gamma max_a Q(s', a) - Q(s, a) of the trained
network on the held-out transitions.

Exit codes: 0 trained and written, 1 bad data (the message names file and line), no
session records under a DATA directory, or MODEL could not be written, 2 usage.
)";

bool parse_double(const std::string& s, double& out) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return !s.empty() && r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(out);
}

// DATA as a file of transitions or session turns, or as a directory of session records.
dqn::Dataset read_data(const std::string& data) {
  std::error_code ec;
  if (!fs::is_directory(data, ec)) return dqn::load_transitions(data);
  const auto records = find_session_records({data});
  if (records.empty())
    throw dqn::DataError(data + ": no session records in or below it (directories with session.json and turns.jsonl)");
  dqn::Dataset all;
  for (const auto& record : records) all.append(dqn::load_session_record(record), (record / "turns.jsonl").string());
  return all;
}

void print_sessions(const dqn::Dataset& set) {
  std::cout << "train-policy: " << set.sessions << " session(s), " << set.turns << " turns: " << set.transitions.size()
            << " transitions, " << set.terminal_sessions << " ending at the last answer (terminal)";
  if (set.repairs) std::cout << "; " << set.repairs << " forced repair(s) left out";
  std::cout << "; ended:";
  for (const auto& [reason, n] : set.end_reasons) std::cout << " " << reason << " " << n;
  std::cout << "\n";
}

int cmd_train_policy(const Args& args) {
  std::string data, out, algo = "dqn";
  long long epochs = 100, seed = 1, batch = 32, target_update = 50, nfq_epochs = 200;
  double holdout = 0.2, gamma = 0.9, lr = 1e-3;
  std::vector<int> hidden = {64, 64};
  bool quiet = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&](std::string& v) {
      if (i + 1 >= args.size()) return false;
      v = args[++i];
      return true;
    };
    std::string v;
    if (a == "--quiet") {
      quiet = true;
    } else if (a == "--algo" || a == "--out" || a == "--epochs" || a == "--hidden" || a == "--seed" ||
               a == "--holdout" || a == "--gamma" || a == "--lr" || a == "--batch" || a == "--target-update" ||
               a == "--nfq-epochs") {
      if (!value(v)) return usage_error(a + " needs a value", kTrainPolicyHelp);
      if (a == "--algo") {
        if (!dqn::algorithm_from_string(v))
          return usage_error("--algo must be dqn, ddqn or nfq, got '" + v + "'", kTrainPolicyHelp);
        algo = v;
      } else if (a == "--out") {
        out = v;
      } else if (a == "--epochs") {
        if (!parse_int(v, epochs) || epochs < 1)
          return usage_error("--epochs must be a positive integer, got '" + v + "'", kTrainPolicyHelp);
      } else if (a == "--seed") {
        if (!parse_int(v, seed)) return usage_error("--seed must be an integer, got '" + v + "'", kTrainPolicyHelp);
      } else if (a == "--batch") {
        if (!parse_int(v, batch) || batch < 1)
          return usage_error("--batch must be a positive integer, got '" + v + "'", kTrainPolicyHelp);
      } else if (a == "--target-update") {
        if (!parse_int(v, target_update) || target_update < 1)
          return usage_error("--target-update must be a positive integer, got '" + v + "'", kTrainPolicyHelp);
      } else if (a == "--nfq-epochs") {
        if (!parse_int(v, nfq_epochs) || nfq_epochs < 1)
          return usage_error("--nfq-epochs must be a positive integer, got '" + v + "'", kTrainPolicyHelp);
      } else if (a == "--holdout") {
        if (!parse_double(v, holdout) || holdout < 0 || holdout > 0.9)
          return usage_error("--holdout must be a number in [0, 0.9], got '" + v + "'", kTrainPolicyHelp);
      } else if (a == "--gamma") {
        if (!parse_double(v, gamma) || gamma < 0 || gamma > 1)
          return usage_error("--gamma must be a number in [0, 1], got '" + v + "'", kTrainPolicyHelp);
      } else if (a == "--lr") {
        if (!parse_double(v, lr) || lr <= 0 || lr > 1)
          return usage_error("--lr must be in (0, 1], got '" + v + "'", kTrainPolicyHelp);
      } else if (a == "--hidden") {
        hidden.clear();
        std::size_t start = 0;
        while (start <= v.size()) {
          const std::size_t comma = std::min(v.find(',', start), v.size());
          long long n = 0;
          if (!parse_int(v.substr(start, comma - start), n) || n < 1 || n > 4096)
            return usage_error("--hidden must be sizes like 64,64 (each 1..4096), got '" + v + "'", kTrainPolicyHelp);
          hidden.push_back(static_cast<int>(n));
          start = comma + 1;
        }
      }
    } else if (a.rfind("--", 0) == 0) {
      return usage_error("unknown option " + a, kTrainPolicyHelp);
    } else if (data.empty()) {
      data = a;
    } else {
      return usage_error("vita train-policy takes one DATA, got '" + data + "' and '" + a + "'", kTrainPolicyHelp);
    }
  }
  if (data.empty())
    return usage_error("vita train-policy needs DATA (session records or a file of transitions)", kTrainPolicyHelp);
  if (out.empty()) return usage_error("vita train-policy needs --out MODEL", kTrainPolicyHelp);

  dqn::Dataset set;
  try {
    set = read_data(data);
  } catch (const dqn::DataError& e) {
    std::cerr << "vita train-policy: " << e.what() << "\n";
    return kInvalid;
  }
  for (const auto& warning : set.warnings) std::cerr << "vita train-policy: warning: " << warning << "\n";
  if (set.transitions.size() < 2) {
    std::cerr << "vita train-policy: " << data << ": needs at least 2 transitions, found " << set.transitions.size()
              << "\n";
    return kInvalid;
  }

  dqn::AgentConfig config;
  config.algorithm = *dqn::algorithm_from_string(algo);
  config.gamma = gamma;
  config.lr = lr;
  config.batch = static_cast<int>(batch);
  config.target_update = static_cast<int>(target_update);
  config.nfq_epochs = static_cast<int>(nfq_epochs);
  std::vector<int> layers = {set.state_dim};
  layers.insert(layers.end(), hidden.begin(), hidden.end());
  layers.push_back(3);
  dqn::Agent agent(config, layers, static_cast<std::uint64_t>(seed));
  // The model records the ranges of state it accepts; policy.dqn clips its inputs to them. For
  // the dialogue state they are the bounds of its definition (the data were clipped to those when
  // read): the box of one simulated data set alone would clip a coachee's ordinary minute of
  // speech, and would pin the rupture entries of a model trained without ruptures at 0 for
  // good, so that online learning could never use them. Other state sizes get the data's box.
  dqn::InputRanges ranges = dqn::InputRanges::covering(set.transitions);
  if (ranges.size() == dqn::dialogue_state_bounds().size()) ranges = ranges.united(dqn::dialogue_state_bounds());
  agent.set_input_ranges(std::move(ranges));

  // The split is drawn from the agent's seeded generator, so a seed fixes the whole run.
  std::vector<std::size_t> order(set.transitions.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::shuffle(order.begin(), order.end(), agent.rng());
  const auto n_hold = static_cast<std::size_t>(holdout * static_cast<double>(order.size()));
  std::vector<dqn::Transition> train, held;
  for (std::size_t i = 0; i < order.size(); ++i) (i < n_hold ? held : train).push_back(set.transitions[order[i]]);

  if (set.sessions) print_sessions(set);
  std::cout << "train-policy: " << data << ": " << set.transitions.size() << " transitions (state size "
            << set.state_dim << ")";
  if (set.skipped) std::cout << ", " << set.skipped << " line(s) skipped";
  std::cout << "; " << train.size() << " for training, " << held.size() << " held out; " << algo << ", layers";
  for (int l : layers) std::cout << " " << l;
  std::cout << "\n";
  if (set.state_dim != 11)
    std::cout << "train-policy: note: policy.dqn expects 11 state values; this model has " << set.state_dim << "\n";
  if (set.clipped)
    std::cout << "train-policy: note: " << set.clipped << " state value(s) beyond the dialogue state's bounds were "
              << "clipped to them (docs/policy-model-format.md); the first: " << set.clipped_example << "\n";

  char line[160];
  for (long long e = 1; e <= epochs; ++e) {
    const dqn::LossStats st = agent.train_epoch(train);
    if (!quiet) {
      std::snprintf(line, sizeof line, "epoch %lld/%lld  train huber %.6f  mse %.6f", e, epochs, st.huber, st.mse);
      std::cout << line;
      if (!held.empty()) {
        const dqn::LossStats h = agent.td_error(held);
        std::snprintf(line, sizeof line, "  held-out huber %.6f  mse %.6f", h.huber, h.mse);
        std::cout << line;
      }
      std::cout << "\n" << std::flush;
    }
  }
  if (held.empty()) {
    std::cout << "held-out TD error: none (--holdout 0)\n";
  } else {
    const dqn::LossStats h = agent.td_error(held);
    std::snprintf(line, sizeof line, "held-out TD error: huber %.6f  mse %.6f  (%zu transitions)", h.huber, h.mse,
                  h.count);
    std::cout << line << "\n";
  }

  nlohmann::json meta = {{"created_by", "vita train-policy"},
                         {"created", vita::dqn::utc_timestamp()},
                         {"data", data},
                         {"transitions", set.transitions.size()},
                         {"holdout", held.size()},
                         {"epochs", epochs},
                         {"seed", seed}};
  if (set.sessions) meta["sessions"] = set.sessions;
  if (!held.empty()) {
    const dqn::LossStats h = agent.td_error(held);
    meta["holdout_td_huber"] = h.huber;
    meta["holdout_td_mse"] = h.mse;
  }
  // The generic model carries no replay buffer: each coachee's buffer holds their own turns.
  agent.replay() = dqn::ReplayBuffer(config.replay_capacity);
  try {
    dqn::save_model(out, agent, meta);
  } catch (const std::exception& e) {
    std::cerr << "vita train-policy: " << e.what() << "\n";
    return kInvalid;
  }
  std::cout << "wrote " << out << "\n";
  return kOk;
}

const CommandRegistration registration({"train-policy",
                                        "vita train-policy DATA --out MODEL [--algo dqn|ddqn|nfq] [--epochs N] "
                                        "[--hidden 64,64] [--seed N] [--holdout F]",
                                        kTrainPolicyHelp, &cmd_train_policy});

}  // namespace
}  // namespace vita::cli
