// policy.random: chooses each dialogue action at random, with fixed weights. It is the
// behaviour policy that collects pre-training data in simulation (every action tried in
// every kind of state, as batch RL needs), and the chance baseline a study can compare to.
#include <vita/vita.hpp>

#include <cmath>
#include <numeric>
#include <random>

namespace {

using nlohmann::json;

const char* const kActionNames[] = {"summarise", "follow_up", "new_episode", "repair"};

class RandomPolicy final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("policy.random", vita::Kind::policy,
                     "Random dialogue policy: each action with a fixed probability (data collection, baseline)");
    c.version = "0.1.0";
    c.offer("decide", "record", "action",
            "{coachee, week, turn, state[11], reward|null, forced|null, end} -> a random action")
        .returning("action", std::vector<std::string>(std::begin(kActionNames), std::end(kActionNames)));
    c.param("weights", vita::ParamType::number_list, "Relative weights of summarise, follow_up, new_episode")
        .def(json::array({1.0, 1.0, 1.0}));
    c.param("seed", vita::ParamType::integer, "Seeds the draws; the same seed and requests give the same actions")
        .def(1);
    return c;
  }

  void configure(const vita::Params& p) override {
    const auto w = p.get<std::vector<double>>("weights");
    if (w.size() != 3)
      throw vita::ConfigError("weights",
                              "parameter 'weights': expected 3 weights (summarise, follow_up, new_episode), got " +
                                  std::to_string(w.size()));
    for (std::size_t i = 0; i < w.size(); ++i)
      if (!std::isfinite(w[i]) || w[i] < 0)
        throw vita::ConfigError("weights", "parameter 'weights[" + std::to_string(i) + "]': expected a weight >= 0");
    if (std::accumulate(w.begin(), w.end(), 0.0) <= 0)
      throw vita::ConfigError("weights", "parameter 'weights': at least one weight must be above 0");
    choose_ = std::discrete_distribution<int>(w.begin(), w.end());
    rng_.seed(static_cast<std::uint64_t>(p.get<std::int64_t>("seed")));
  }

  vita::Message on_request(vita::Context&, std::string_view service, const vita::Message& request) override {
    if (service != "decide") throw std::invalid_argument("policy.random offers only 'decide'");
    const json f = vita::msg::Record::from_message(request).fields;
    if (!f.is_object()) throw std::invalid_argument("decide: the request must be a record");
    vita::msg::DialogueAction a;
    const json forced = f.value("forced", json());
    if (!forced.is_null()) {
      int index = -1;
      for (int i = 0; i < 4; ++i)
        if (forced.is_string() && forced.get<std::string>() == kActionNames[i]) index = i;
      if (index < 0)
        throw std::invalid_argument(
            "decide: 'forced' must be null or one of summarise, follow_up, new_episode, repair; got " + forced.dump());
      a.index = index;
      a.forced = true;
      a.reason = "forced";
    } else {
      a.index = choose_(rng_);
      a.reason = "random";
    }
    a.action = kActionNames[a.index];
    return a.to_message();
  }

 private:
  std::discrete_distribution<int> choose_;
  std::mt19937_64 rng_;
};

}  // namespace

VITA_PLUGIN(RandomPolicy)
