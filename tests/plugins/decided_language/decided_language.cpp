// test.decided_language: a language back-end that serves only the policy's decided actions,
// as language.openai did before it served the exercise's scripted lines. The validator must
// refuse it in a session tree that also asks for the introduction or the closing.
#include <vita/vita.hpp>

#include <algorithm>
#include <stdexcept>

namespace {

const std::vector<std::string> kServed = {"summarise", "follow_up", "new_episode", "repair"};

class DecidedLanguage final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.decided_language", vita::Kind::language, "Lines for the decided actions only");
    c.offer("generate", "record", "utterance", "A line for summarise, follow_up, new_episode or repair")
        .accepting("fields.action", kServed);
    c.param("exercises_dir", vita::ParamType::path, "Accepted like the real back-ends', not read").def("");
    return c;
  }

  vita::Message on_request(vita::Context&, std::string_view, const vita::Message& request) override {
    const auto fields = vita::msg::Record::from_message(request).fields;
    const std::string action = fields.value("action", "");
    if (std::find(kServed.begin(), kServed.end(), action) == kServed.end())
      throw std::runtime_error("generate: unknown action \"" + action + "\"");
    vita::msg::Utterance u;
    u.text = "A line for " + action + ".";
    return u.to_message();
  }
};

}  // namespace

VITA_PLUGIN(DecidedLanguage)
