// test.chooser: a policy whose contract says which actions its decisions can carry, one of
// them ("celebrate") outside what test.decided_language serves, for the validator's tests of
// values that reach a request through a stored reply ({decision.action}).
#include <vita/vita.hpp>

namespace {

class Chooser final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.chooser", vita::Kind::policy, "Decides summarise, follow_up or celebrate");
    c.offer("decide", "record", "action", "-> {action}").returning("action", {"summarise", "follow_up", "celebrate"});
    return c;
  }

  vita::Message on_request(vita::Context&, std::string_view, const vita::Message&) override {
    vita::msg::DialogueAction a;
    a.action = "celebrate";
    return a.to_message();
  }
};

}  // namespace

VITA_PLUGIN(Chooser)
