// A detector whose contract uses every parameter type, optional and required ports and
// calls, and an offered service: the validator's tests check pipeline files against it.
#include <vita/vita.hpp>

namespace {

class Typed : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.typed", vita::Kind::detector, "contract fixture for validation tests");
    c.input("text", "text", "text to classify");
    c.optional_input("audio", "audio", "audio, unused");
    c.output("events", "event", "one event per text");
    c.offer("classify", "text", "event", "classifies one text");
    c.call("decide", "record", "action", "asks a policy, when wired", false);
    c.param("threshold", vita::ParamType::number, "minimum probability").range(0.0, 1.0);
    c.param("mode", vita::ParamType::string, "how to classify").def("fast").one_of({"fast", "exact"});
    c.param("model", vita::ParamType::path, "model file").def("models/default.bin");
    c.param("rate", vita::ParamType::integer, "sample rate").def(16000).range(1, 48000);
    c.param("labels", vita::ParamType::string_list, "labels to emit").def(nlohmann::json::array({"calm"}));
    c.param("weights", vita::ParamType::number_list, "per-label weights").def(nlohmann::json::array());
    c.param("verbose", vita::ParamType::boolean, "log every text").def(false);
    c.param("extra", vita::ParamType::table, "free-form settings").def(nlohmann::json::object());
    return c;
  }

  void configure(const vita::Params& params) override { threshold_ = params.get<double>("threshold"); }

  void on_message(vita::Context& ctx, const vita::Input& input) override {
    ctx.publish("events", classify(vita::msg::Text::from_message(input.message)).to_message());
  }

  vita::Message on_request(vita::Context&, std::string_view, const vita::Message& request) override {
    return classify(vita::msg::Text::from_message(request)).to_message();
  }

 private:
  vita::msg::Event classify(const vita::msg::Text& text) const {
    vita::msg::Event e;
    e.label = text.text.empty() ? "empty" : "text";
    e.probability = threshold_;
    return e;
  }
  double threshold_ = 0.5;
};

}  // namespace

VITA_PLUGIN(Typed)
