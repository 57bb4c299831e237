#include <vita_dqn/agent.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace vita::dqn {

std::string to_string(Algorithm a) {
  switch (a) {
    case Algorithm::dqn: return "dqn";
    case Algorithm::ddqn: return "ddqn";
    case Algorithm::nfq: return "nfq";
  }
  return "?";
}

std::optional<Algorithm> algorithm_from_string(const std::string& name) {
  if (name == "dqn") return Algorithm::dqn;
  if (name == "ddqn") return Algorithm::ddqn;
  if (name == "nfq") return Algorithm::nfq;
  return std::nullopt;
}

std::optional<EpsilonSchedule> schedule_from_string(const std::string& name) {
  if (name == "constant") return EpsilonSchedule::constant;
  if (name == "linear") return EpsilonSchedule::linear;
  if (name == "exponential") return EpsilonSchedule::exponential;
  return std::nullopt;
}

double Exploration::at(std::int64_t decisions) const {
  const double d = static_cast<double>(decisions);
  switch (schedule) {
    case EpsilonSchedule::constant: return epsilon;
    case EpsilonSchedule::linear: {
      if (d >= decay_decisions) return std::min(epsilon, epsilon_min);
      return epsilon + (std::min(epsilon, epsilon_min) - epsilon) * d / decay_decisions;
    }
    case EpsilonSchedule::exponential: {
      const double floor = std::min(epsilon, epsilon_min);
      return floor + (epsilon - floor) * std::exp(-d / decay_decisions);
    }
  }
  return epsilon;
}

std::vector<InputRanges::Clipped> InputRanges::clip(Eigen::Ref<Eigen::VectorXd> x) const {
  std::vector<Clipped> out;
  if (empty()) return out;
  if (x.size() != size())
    throw std::invalid_argument("a state of " + std::to_string(x.size()) + " values, the input ranges have " +
                                std::to_string(size()));
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double v = std::clamp(x[i], min[i], max[i]);
    if (v != x[i]) out.push_back({static_cast<int>(i), x[i], v});
    x[i] = v;
  }
  return out;
}

Eigen::VectorXd InputRanges::clipped(const Eigen::Ref<const Eigen::VectorXd>& x) const {
  Eigen::VectorXd y = x;
  clip(y);
  return y;
}

InputRanges InputRanges::covering(const std::vector<Transition>& data) {
  InputRanges r;
  if (data.empty()) return r;
  r.min = r.max = data.front().state;
  for (const Transition& t : data)
    for (const Eigen::VectorXd* s : {&t.state, &t.next_state}) {
      r.min = r.min.cwiseMin(*s);
      r.max = r.max.cwiseMax(*s);
    }
  return r;
}

InputRanges InputRanges::united(const InputRanges& other) const {
  if (empty()) return other;
  if (other.empty()) return *this;
  if (other.size() != size()) throw std::invalid_argument("input ranges of different sizes cannot be united");
  InputRanges r;
  r.min = min.cwiseMin(other.min);
  r.max = max.cwiseMax(other.max);
  return r;
}

const InputRanges& dialogue_state_bounds() {
  static const InputRanges bounds = [] {
    InputRanges b;
    b.min = Eigen::VectorXd::Zero(11);
    b.max.resize(11);
    b.max << 1, 1, 1, 1, 12, 120, 50, 50, 50, 360, 360;
    return b;
  }();
  return bounds;
}

const std::vector<std::string>& dialogue_state_names() {
  static const std::vector<std::string> names = {
      "exercise savouring", "exercise gratitude",      "exercise accomplishment", "exercise optimism",
      "silence / 10 s",     "speech duration (s)",     "summarise count",         "follow_up count",
      "new_episode count",  "windows without rupture", "windows with rupture"};
  return names;
}

ReplayBuffer::ReplayBuffer(std::size_t capacity) : capacity_(capacity) {
  if (capacity_ == 0) throw std::invalid_argument("replay capacity must be at least 1");
}

void ReplayBuffer::push(Transition t) {
  if (data_.size() < capacity_) {
    data_.push_back(std::move(t));
    return;
  }
  data_[head_] = std::move(t);
  head_ = (head_ + 1) % capacity_;
}

const Transition& ReplayBuffer::at(std::size_t i) const {
  if (i >= data_.size()) throw std::out_of_range("replay index out of range");
  return data_[data_.size() < capacity_ ? i : (head_ + i) % capacity_];
}

void ReplayBuffer::set_capacity(std::size_t capacity) {
  if (capacity == 0) throw std::invalid_argument("replay capacity must be at least 1");
  std::vector<Transition> ordered;
  const std::size_t keep = std::min(capacity, data_.size());
  ordered.reserve(keep);
  for (std::size_t i = data_.size() - keep; i < data_.size(); ++i) ordered.push_back(at(i));
  data_ = std::move(ordered);
  capacity_ = capacity;
  head_ = 0;
}

void Batch::resize(int state_dim, Eigen::Index n) {
  s.resize(state_dim, n);
  s2.resize(state_dim, n);
  a.resize(static_cast<std::size_t>(n));
  r.resize(n);
  done.resize(n);
}

void Batch::set(Eigen::Index j, const Transition& t) {
  s.col(j) = t.state;
  s2.col(j) = t.next_state;
  a[static_cast<std::size_t>(j)] = t.action;
  r[j] = t.reward;
  done[j] = t.done ? 1.0 : 0.0;
}

Agent::Agent(AgentConfig config, std::vector<int> layers, std::uint64_t seed)
    : config_(config), online_(std::move(layers)), replay_(config.replay_capacity), rng_(seed) {
  online_.init(rng_);
  target_ = online_;
  adam_.lr = config_.lr;
  adam_.reset(online_.parameter_count());
}

void Agent::set_config(const AgentConfig& config) {
  config_ = config;
  adam_.lr = config.lr;
  if (replay_.capacity() != config.replay_capacity) replay_.set_capacity(config.replay_capacity);
}

void Agent::set_input_ranges(InputRanges ranges) {
  if (!ranges.empty()) {
    if (ranges.size() != state_dim() || ranges.max.size() != state_dim())
      throw std::invalid_argument("input ranges of " + std::to_string(ranges.size()) + " values for a network of " +
                                  std::to_string(state_dim()) + " inputs");
    if ((ranges.min.array() > ranges.max.array()).any()) throw std::invalid_argument("input ranges with min > max");
  }
  ranges_ = std::move(ranges);
}

Eigen::VectorXd Agent::q_values(const Eigen::Ref<const Eigen::VectorXd>& state) const {
  return online_.predict(ranges_.clipped(state));
}

int Agent::greedy(const Eigen::Ref<const Eigen::VectorXd>& state) const {
  Eigen::Index best = 0;
  q_values(state).maxCoeff(&best);
  return static_cast<int>(best);
}

Choice Agent::choose(const Eigen::Ref<const Eigen::VectorXd>& state, const Exploration& exploration) {
  Choice c;
  c.q = q_values(state);
  const double eps = exploration.at(decisions_);
  ++decisions_;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (u(rng_) < eps) {
    std::uniform_int_distribution<int> pick(0, actions() - 1);
    c.index = pick(rng_);
    c.explored = true;
  } else {
    Eigen::Index best = 0;
    c.q.maxCoeff(&best);
    c.index = static_cast<int>(best);
  }
  return c;
}

void Agent::remember(Transition t) {
  if (t.state.size() != state_dim() || t.next_state.size() != state_dim())
    throw std::invalid_argument("transition state size differs from the network's input");
  if (t.action < 0 || t.action >= actions()) throw std::invalid_argument("transition action out of range");
  ranges_.clip(t.state);
  ranges_.clip(t.next_state);
  replay_.push(std::move(t));
}

LossStats Agent::learn(int steps) {
  LossStats last;
  if (replay_.empty()) return last;
  if (config_.algorithm == Algorithm::nfq) {
    batch_.resize(state_dim(), static_cast<Eigen::Index>(replay_.size()));
    for (std::size_t i = 0; i < replay_.size(); ++i) batch_.set(static_cast<Eigen::Index>(i), replay_.at(i));
    for (int k = 0; k < steps; ++k) last = fitted_q_iteration(batch_);
    return last;
  }
  const auto n =
      static_cast<Eigen::Index>(std::min<std::size_t>(static_cast<std::size_t>(config_.batch), replay_.size()));
  std::uniform_int_distribution<std::size_t> pick(0, replay_.size() - 1);
  for (int k = 0; k < steps; ++k) {
    batch_.resize(state_dim(), n);
    for (Eigen::Index j = 0; j < n; ++j) batch_.set(j, replay_.at(pick(rng_)));
    last = gradient_step(batch_);
  }
  return last;
}

void Agent::targets(const Batch& b, bool from_online, Eigen::VectorXd& y) {
  const Eigen::Index n = b.size();
  y.resize(n);
  Mlp& evaluator = from_online ? online_ : target_;
  if (config_.algorithm == Algorithm::ddqn && !from_online) {
    // Double DQN: the online network picks the next action, the target network values it.
    next_q_ = online_.forward(b.s2);
    const Eigen::MatrixXd& qt = target_.forward(b.s2);
    for (Eigen::Index j = 0; j < n; ++j) {
      Eigen::Index best = 0;
      next_q_.col(j).maxCoeff(&best);
      y[j] = b.r[j] + config_.gamma * (1.0 - b.done[j]) * qt(best, j);
    }
    return;
  }
  const Eigen::MatrixXd& q2 = evaluator.forward(b.s2);
  for (Eigen::Index j = 0; j < n; ++j) y[j] = b.r[j] + config_.gamma * (1.0 - b.done[j]) * q2.col(j).maxCoeff();
}

void Agent::after_step() {
  ++updates_;
  if (config_.target_tau > 0) {
    target_.params() += config_.target_tau * (online_.params() - target_.params());
  } else if (config_.target_update > 0 && updates_ % config_.target_update == 0) {
    target_.params() = online_.params();
  }
}

LossStats Agent::loss_and_output_gradient(const Eigen::MatrixXd& q, const Batch& b) {
  const Eigen::Index n = b.size();
  d_out_.setZero(q.rows(), n);
  LossStats st;
  st.count = static_cast<std::size_t>(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    const int a = b.a[static_cast<std::size_t>(j)];
    const double e = q(a, j) - y_[j];
    st.huber += huber(e, config_.huber_delta);
    st.mse += e * e;
    d_out_(a, j) = huber_grad(e, config_.huber_delta) / static_cast<double>(n);
  }
  st.huber /= static_cast<double>(n);
  st.mse /= static_cast<double>(n);
  return st;
}

LossStats Agent::gradient_step(const Batch& b) {
  targets(b, false, y_);
  const LossStats st = loss_and_output_gradient(online_.forward(b.s), b);
  online_.backward(d_out_, grad_);
  adam_.step(online_.params(), grad_);
  after_step();
  return st;
}

LossStats Agent::fitted_q_iteration(const Batch& all) {
  targets(all, true, y_);
  rprop_.reset(online_.parameter_count());
  LossStats st;
  double prev = std::numeric_limits<double>::infinity();
  for (int epoch = 0; epoch < config_.nfq_epochs; ++epoch) {
    st = loss_and_output_gradient(online_.forward(all.s), all);
    if (std::isfinite(prev) && std::abs(prev - st.huber) <= config_.nfq_tolerance * (1.0 + prev)) break;
    prev = st.huber;
    online_.backward(d_out_, grad_);
    rprop_.step(online_.params(), grad_);
  }
  ++updates_;
  // NFQ has no separate target network; keep the copy in step so that saved files agree.
  target_.params() = online_.params();
  return st;
}

LossStats Agent::td_error(const std::vector<Transition>& data) {
  LossStats st;
  if (data.empty()) return st;
  Batch b;
  b.resize(state_dim(), static_cast<Eigen::Index>(data.size()));
  for (std::size_t i = 0; i < data.size(); ++i) b.set(static_cast<Eigen::Index>(i), data[i]);
  Eigen::VectorXd y;
  targets(b, true, y);
  const Eigen::MatrixXd& q = online_.forward(b.s);
  for (Eigen::Index j = 0; j < b.size(); ++j) {
    const double e = q(b.a[static_cast<std::size_t>(j)], j) - y[j];
    st.huber += huber(e, config_.huber_delta);
    st.mse += e * e;
  }
  st.count = data.size();
  st.huber /= static_cast<double>(data.size());
  st.mse /= static_cast<double>(data.size());
  return st;
}

LossStats Agent::train_epoch(const std::vector<Transition>& data) {
  LossStats total;
  if (data.empty()) return total;
  if (config_.algorithm == Algorithm::nfq) {
    Batch all;
    all.resize(state_dim(), static_cast<Eigen::Index>(data.size()));
    for (std::size_t i = 0; i < data.size(); ++i) all.set(static_cast<Eigen::Index>(i), data[i]);
    return fitted_q_iteration(all);
  }
  order_.resize(data.size());
  std::iota(order_.begin(), order_.end(), std::size_t{0});
  std::shuffle(order_.begin(), order_.end(), rng_);
  const std::size_t bs = static_cast<std::size_t>(config_.batch);
  for (std::size_t start = 0; start < data.size(); start += bs) {
    const std::size_t n = std::min(bs, data.size() - start);
    batch_.resize(state_dim(), static_cast<Eigen::Index>(n));
    for (std::size_t j = 0; j < n; ++j) batch_.set(static_cast<Eigen::Index>(j), data[order_[start + j]]);
    const LossStats st = gradient_step(batch_);
    total.huber += st.huber * static_cast<double>(n);
    total.mse += st.mse * static_cast<double>(n);
    total.count += n;
  }
  total.huber /= static_cast<double>(total.count);
  total.mse /= static_cast<double>(total.count);
  return total;
}

}  // namespace vita::dqn
