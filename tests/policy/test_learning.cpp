// DQN, Double DQN and NFQ learn small problems whose right answers are known: a contextual
// bandit (the best action depends on the state) and a two-step chain in which the greedy
// immediate reward is the wrong choice, so only bootstrapping finds the optimum.
#include <vita_dqn/agent.hpp>

#include <catch2/catch.hpp>

using namespace vita::dqn;

namespace {

Eigen::VectorXd one_hot(int dim, int i) {
  Eigen::VectorXd v = Eigen::VectorXd::Zero(dim);
  v[i] = 1.0;
  return v;
}

// Context c in {0,1,2}; the reward is 1 for action c and 0 otherwise; one step per episode.
std::vector<Transition> bandit_data(int n, std::uint64_t seed) {
  Rng rng(seed);
  std::uniform_int_distribution<int> pick(0, 2);
  std::vector<Transition> data;
  for (int i = 0; i < n; ++i) {
    Transition t;
    const int c = pick(rng);
    t.state = one_hot(3, c);
    t.action = pick(rng);
    t.reward = t.action == c ? 1.0 : 0.0;
    t.next_state = t.state;
    t.done = true;
    data.push_back(t);
  }
  return data;
}

// From A, action 0 pays 1 and ends, action 1 pays 0 and leads to B, action 2 pays 0 and
// ends. From B, action 2 pays 5; the others pay 0. Both end there. With gamma 0.9:
// Q(A,1) = 4.5 > Q(A,0) = 1.
std::vector<Transition> chain_data() {
  const Eigen::VectorXd A = one_hot(2, 0), B = one_hot(2, 1);
  std::vector<Transition> data;
  for (int rep = 0; rep < 20; ++rep) {
    data.push_back({A, 0, 1.0, A, true});
    data.push_back({A, 1, 0.0, B, false});
    data.push_back({A, 2, 0.0, A, true});
    data.push_back({B, 0, 0.0, B, true});
    data.push_back({B, 1, 0.0, B, true});
    data.push_back({B, 2, 5.0, B, true});
  }
  return data;
}

AgentConfig config_for(Algorithm algo) {
  AgentConfig c;
  c.algorithm = algo;
  c.gamma = 0.9;
  c.lr = 0.01;
  c.batch = 16;
  c.target_update = 20;
  c.nfq_epochs = 300;
  return c;
}

}  // namespace

TEST_CASE("offline training learns the contextual bandit", "[policy][learning]") {
  for (Algorithm algo : {Algorithm::dqn, Algorithm::ddqn, Algorithm::nfq}) {
    DYNAMIC_SECTION(to_string(algo)) {
      Agent agent(config_for(algo), {3, 16, 3}, 5);
      const auto data = bandit_data(300, 9);
      const double before = agent.td_error(data).mse;
      for (int e = 0; e < (algo == Algorithm::nfq ? 10 : 60); ++e) agent.train_epoch(data);
      for (int c = 0; c < 3; ++c) {
        INFO("context " << c << " Q " << agent.q_values(one_hot(3, c)).transpose());
        CHECK(agent.greedy(one_hot(3, c)) == c);
      }
      CHECK(agent.td_error(data).mse < before);
      // Q of the right action approaches the reward of 1, the others 0.
      CHECK(agent.q_values(one_hot(3, 1))[1] == Approx(1.0).margin(0.2));
      CHECK(agent.q_values(one_hot(3, 1))[0] == Approx(0.0).margin(0.2));
    }
  }
}

TEST_CASE("offline training bootstraps through a two-step chain", "[policy][learning]") {
  for (Algorithm algo : {Algorithm::dqn, Algorithm::ddqn, Algorithm::nfq}) {
    DYNAMIC_SECTION(to_string(algo)) {
      Agent agent(config_for(algo), {2, 16, 3}, 3);
      const auto data = chain_data();
      for (int e = 0; e < (algo == Algorithm::nfq ? 20 : 150); ++e) agent.train_epoch(data);
      const Eigen::VectorXd A = one_hot(2, 0), B = one_hot(2, 1);
      INFO("Q(A) " << agent.q_values(A).transpose() << "  Q(B) " << agent.q_values(B).transpose());
      CHECK(agent.greedy(B) == 2);
      CHECK(agent.greedy(A) == 1);
      CHECK(agent.q_values(A)[1] == Approx(4.5).margin(0.6));
    }
  }
}

TEST_CASE("online learning from the replay buffer picks up the bandit", "[policy][learning]") {
  for (Algorithm algo : {Algorithm::dqn, Algorithm::ddqn, Algorithm::nfq}) {
    DYNAMIC_SECTION(to_string(algo)) {
      AgentConfig cfg = config_for(algo);
      cfg.replay_capacity = 500;
      cfg.nfq_epochs = 50;
      Agent agent(cfg, {3, 16, 3}, 11);
      Exploration explore;
      explore.epsilon = 1.0;  // act at random: every (context, action) pair gets seen
      Rng env(2);
      std::uniform_int_distribution<int> pick(0, 2);
      for (int step = 0; step < 300; ++step) {
        const int c = pick(env);
        const Choice choice = agent.choose(one_hot(3, c), explore);
        CHECK(choice.explored);
        agent.remember({one_hot(3, c), choice.index, choice.index == c ? 1.0 : 0.0, one_hot(3, c), true});
        agent.learn(algo == Algorithm::nfq ? (step % 30 == 29 ? 1 : 0) : 2);
      }
      CHECK(agent.decisions() == 300);
      CHECK(agent.replay().size() == 300);
      for (int c = 0; c < 3; ++c) CHECK(agent.greedy(one_hot(3, c)) == c);
    }
  }
}

TEST_CASE("the same seed gives the same network and the same choices", "[policy][learning]") {
  Exploration explore;
  explore.epsilon = 0.5;
  auto run = [&](std::uint64_t seed) {
    Agent agent(config_for(Algorithm::dqn), {3, 8, 3}, seed);
    std::vector<int> picks;
    for (int i = 0; i < 40; ++i) {
      const Choice c = agent.choose(one_hot(3, i % 3), explore);
      picks.push_back(c.index * 2 + (c.explored ? 1 : 0));
      agent.remember({one_hot(3, i % 3), c.index, 1.0, one_hot(3, (i + 1) % 3), false});
      agent.learn(1);
    }
    return std::make_pair(picks, agent.online().params());
  };
  const auto a = run(17), b = run(17), c = run(18);
  CHECK(a.first == b.first);
  CHECK(a.second == b.second);
  CHECK(a.first != c.first);
}
