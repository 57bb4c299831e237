// A node rejecting a parameter combination its contract cannot express.
#include <vita/plugin.hpp>

namespace {
class ThrowsConfigure : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.throws_configure", vita::Kind::utility, "configure rejects low <= high");
    c.param("low", vita::ParamType::number, "lower bound").def(1.0);
    c.param("high", vita::ParamType::number, "upper bound").def(0.0);
    return c;
  }
  void configure(const vita::Params& params) override {
    if (params.get<double>("low") >= params.get<double>("high"))
      throw vita::ConfigError("high", "'high' must be greater than 'low'");
  }
};
}  // namespace

VITA_PLUGIN(ThrowsConfigure)
