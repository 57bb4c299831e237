// policy.scripted: the paper's pre-scripted policy (PS). It plays a fixed sequence of actions
// whatever the coachee says, so a study can compare learned policies against it.
#include <vita/vita.hpp>

#include <map>

namespace {

using nlohmann::json;

const char* const kActionNames[] = {"summarise", "follow_up", "new_episode", "repair"};

int action_index(const std::string& name) {
  for (int i = 0; i < 4; ++i)
    if (name == kActionNames[i]) return i;
  return -1;
}

class ScriptedPolicy final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("policy.scripted", vita::Kind::policy,
                     "Pre-scripted dialogue policy (PS): a fixed action sequence, whatever the coachee says");
    c.version = "0.1.0";
    c.offer("decide", "record", "action",
            "{coachee, week, turn, state[11], reward|null, forced|null, end} -> the next action of the script")
        .returning("action", std::vector<std::string>(std::begin(kActionNames), std::end(kActionNames)));
    c.param("sequence", vita::ParamType::string_list,
            "Actions in order (summarise, follow_up, new_episode), one per decided turn")
        .def(json::array({"follow_up", "summarise", "new_episode"}))
        .at_least(1);
    c.param("after_end", vita::ParamType::string, "When the sequence runs out: cycle from the start, or hold the last")
        .def("cycle")
        .one_of({"cycle", "hold"});
    return c;
  }

  void configure(const vita::Params& p) override {
    const auto names = p.get<std::vector<std::string>>("sequence");
    if (names.empty()) throw vita::ConfigError("sequence", "parameter 'sequence' needs at least one action");
    sequence_.clear();
    for (std::size_t i = 0; i < names.size(); ++i) {
      const int a = action_index(names[i]);
      // Repair answers a rupture; a script cannot know when one happens, the session forces it.
      if (a < 0 || a == 3)
        throw vita::ConfigError("sequence", "parameter 'sequence[" + std::to_string(i) + "]': \"" + names[i] +
                                                "\" is not summarise, follow_up or new_episode");
      sequence_.push_back(a);
    }
    hold_ = p.get<std::string>("after_end") == "hold";
  }

  vita::Message on_request(vita::Context&, std::string_view service, const vita::Message& request) override {
    if (service != "decide") throw std::invalid_argument("policy.scripted offers only 'decide'");
    const json f = vita::msg::Record::from_message(request).fields;
    if (!f.is_object()) throw std::invalid_argument("decide: the request must be a record");
    std::string coachee;
    if (f.contains("coachee") && f["coachee"].is_string()) coachee = f["coachee"].get<std::string>();
    const bool first = !f.contains("reward") || f["reward"].is_null();
    const bool end = f.contains("end") && f["end"].is_boolean() && f["end"].get<bool>();
    int forced = -1;
    if (f.contains("forced") && !f["forced"].is_null()) {
      forced = f["forced"].is_string() ? action_index(f["forced"].get<std::string>()) : -1;
      if (forced < 0)
        throw std::invalid_argument(
            "decide: 'forced' must be null or one of summarise, follow_up, new_episode, repair; got " +
            f["forced"].dump());
    }

    // A first decision (no reward yet) starts the coachee's script again.
    std::size_t& pos = position_[coachee];
    if (first) pos = 0;
    vita::msg::DialogueAction a;
    if (end) {
      position_.erase(coachee);
      a.index = sequence_.back();
      a.reason = "script";
    } else if (forced >= 0) {
      // A forced action replaces this turn; the script resumes where it was.
      a.index = forced;
      a.forced = true;
      a.reason = "forced";
    } else {
      const std::size_t n = sequence_.size();
      a.index = sequence_[pos < n ? pos : (hold_ ? n - 1 : pos % n)];
      ++pos;
      a.reason = "script";
    }
    a.action = kActionNames[a.index];
    return a.to_message();
  }

 private:
  std::vector<int> sequence_;
  bool hold_ = false;
  std::map<std::string, std::size_t> position_;
};

}  // namespace

VITA_PLUGIN(ScriptedPolicy)
