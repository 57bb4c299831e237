// Deep Q-learning on top of the network: the replay buffer, DQN / Double DQN minibatch
// steps, NFQ fitted Q iteration, epsilon-greedy choice, and offline training over a data set.
#pragma once

#include <vita_dqn/network.hpp>

#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace vita::dqn {

enum class Algorithm { dqn, ddqn, nfq };
std::string to_string(Algorithm a);
std::optional<Algorithm> algorithm_from_string(const std::string& name);

struct Transition {
  Eigen::VectorXd state;
  int action = 0;
  double reward = 0;
  Eigen::VectorXd next_state;
  bool done = false;
};

// The box of inputs a Q-network was trained on. A ReLU network extrapolates linearly outside
// the data it saw, so one absurd input (a pasted 1 MB answer "lasting" 73,000 s) gives
// absurd Q-values; clipping to the box keeps every decision and every stored transition
// where the network knows something. Empty: no bounds (nothing is clipped).
struct InputRanges {
  Eigen::VectorXd min, max;

  bool empty() const { return min.size() == 0; }
  Eigen::Index size() const { return min.size(); }

  struct Clipped {
    int index = 0;
    double value = 0;  // what came in
    double to = 0;     // the bound it was clipped to
  };
  // Clips x in place and returns the entries that were outside. x has size() entries.
  std::vector<Clipped> clip(Eigen::Ref<Eigen::VectorXd> x) const;
  Eigen::VectorXd clipped(const Eigen::Ref<const Eigen::VectorXd>& x) const;
  // The smallest box holding every state and next state of `data` (empty for no data).
  static InputRanges covering(const std::vector<Transition>& data);
  // The smallest box holding both this one and `other` (of the same size; either may be empty).
  InputRanges united(const InputRanges& other) const;
};

// The dialogue policy's 11 state entries (docs/session-protocol.md, "Observation state") and
// the bounds their definition allows: the exercise one-hot in [0, 1]; silence / 10 up to 12
// (two minutes), speech up to 120 s, action counts up to 50, rupture windows up to 360 (an
// hour of 10 s windows), all >= 0. Model files without `input_ranges` are clipped to these,
// and so are training data when read.
const InputRanges& dialogue_state_bounds();
const std::vector<std::string>& dialogue_state_names();

// A fixed-capacity ring of transitions; the oldest is overwritten when full.
class ReplayBuffer {
 public:
  explicit ReplayBuffer(std::size_t capacity = 10000);

  std::size_t capacity() const { return capacity_; }
  std::size_t size() const { return data_.size(); }
  bool empty() const { return data_.empty(); }
  void push(Transition t);
  // i-th oldest (0 = oldest kept).
  const Transition& at(std::size_t i) const;
  // Keeps the newest transitions when shrinking.
  void set_capacity(std::size_t capacity);

 private:
  std::size_t capacity_;
  std::size_t head_ = 0;  // where the next push goes once full
  std::vector<Transition> data_;
};

// Transitions gathered column-wise for one learning step.
struct Batch {
  Eigen::MatrixXd s, s2;
  std::vector<int> a;
  Eigen::VectorXd r, done;  // done as 0/1
  Eigen::Index size() const { return s.cols(); }
  void resize(int state_dim, Eigen::Index n);
  void set(Eigen::Index j, const Transition& t);
};

struct AgentConfig {
  Algorithm algorithm = Algorithm::dqn;
  double gamma = 0.9;
  double lr = 1e-3;
  int batch = 32;
  std::size_t replay_capacity = 10000;
  int target_update = 50;   // hard copy of the online network every N gradient steps
  double target_tau = 0.0;  // > 0: soft update target += tau * (online - target) every step
  double huber_delta = 1.0;
  int nfq_epochs = 200;         // Rprop epochs per fitted Q iteration (at most)
  double nfq_tolerance = 1e-6;  // ...stopping early when the loss improves by less (relative)
};

enum class EpsilonSchedule { constant, linear, exponential };
std::optional<EpsilonSchedule> schedule_from_string(const std::string& name);

struct Exploration {
  double epsilon = 0.3;
  EpsilonSchedule schedule = EpsilonSchedule::constant;
  double epsilon_min = 0.05;
  double decay_decisions = 1000;  // linear: reaches epsilon_min here; exponential: time constant
  double at(std::int64_t decisions) const;
};

struct Choice {
  int index = 0;
  bool explored = false;
  Eigen::VectorXd q;
};

struct LossStats {
  double huber = 0;
  double mse = 0;
  std::size_t count = 0;
};

class Agent {
 public:
  Agent() = default;
  // A freshly initialised network of the given layer sizes.
  Agent(AgentConfig config, std::vector<int> layers, std::uint64_t seed);

  const AgentConfig& config() const { return config_; }
  // Hyper-parameters may change between sessions; the network and its history stay.
  void set_config(const AgentConfig& config);

  int state_dim() const { return online_.inputs(); }
  int actions() const { return online_.outputs(); }
  Mlp& online() { return online_; }
  const Mlp& online() const { return online_; }
  Mlp& target() { return target_; }
  const Mlp& target() const { return target_; }
  Adam& adam() { return adam_; }
  const Adam& adam() const { return adam_; }
  ReplayBuffer& replay() { return replay_; }
  const ReplayBuffer& replay() const { return replay_; }
  Rng& rng() { return rng_; }
  const Rng& rng() const { return rng_; }
  std::int64_t decisions() const { return decisions_; }
  void set_decisions(std::int64_t d) { decisions_ = d; }
  std::int64_t updates() const { return updates_; }
  void set_updates(std::int64_t u) { updates_ = u; }

  // Every state the network is asked about or learns from is clipped to these first.
  const InputRanges& input_ranges() const { return ranges_; }
  // std::invalid_argument unless empty or of the network's input size with min <= max.
  void set_input_ranges(InputRanges ranges);

  Eigen::VectorXd q_values(const Eigen::Ref<const Eigen::VectorXd>& state) const;
  int greedy(const Eigen::Ref<const Eigen::VectorXd>& state) const;
  // Epsilon-greedy with the agent's RNG; counts the decision for the epsilon schedule.
  Choice choose(const Eigen::Ref<const Eigen::VectorXd>& state, const Exploration& exploration);

  // Online learning: store a transition (clipped to the input ranges), then learn from the replay buffer. DQN/DDQN take
  // `steps` minibatch gradient steps; NFQ runs `steps` fitted Q iterations over the buffer.
  void remember(Transition t);
  LossStats learn(int steps);

  // One DQN/DDQN gradient step on a batch (targets from the target network).
  LossStats gradient_step(const Batch& b);
  // One NFQ iteration: targets from the current network, then Rprop to convergence.
  LossStats fitted_q_iteration(const Batch& all);
  // Bellman residual of the online network on a data set (r + gamma max Q(s') - Q(s, a)).
  LossStats td_error(const std::vector<Transition>& data);

  // Offline (batch) training: one epoch is a shuffled pass of minibatches (DQN/DDQN) or one
  // fitted Q iteration (NFQ). Returns the training loss of the epoch.
  LossStats train_epoch(const std::vector<Transition>& data);

 private:
  void targets(const Batch& b, bool from_online, Eigen::VectorXd& y);
  // Huber loss of Q values `q` (actions x batch) against y_ on the batch's actions; writes
  // the loss gradient w.r.t. q into d_out_. Shared by the DQN step and the NFQ epochs.
  LossStats loss_and_output_gradient(const Eigen::MatrixXd& q, const Batch& b);
  void after_step();

  AgentConfig config_;
  Mlp online_, target_;
  Adam adam_;
  Rprop rprop_;
  ReplayBuffer replay_;
  InputRanges ranges_;
  Rng rng_;
  std::int64_t decisions_ = 0;
  std::int64_t updates_ = 0;
  Batch batch_;
  Eigen::VectorXd y_, grad_;
  Eigen::MatrixXd d_out_, next_q_;
  std::vector<std::size_t> order_;
};

}  // namespace vita::dqn
