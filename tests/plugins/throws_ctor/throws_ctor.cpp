// A node whose constructor fails, like a driver that opens its device too early.
#include <vita/plugin.hpp>

#include <stdexcept>

namespace {
class ThrowsCtor : public vita::Node {
 public:
  ThrowsCtor() { throw std::runtime_error("sensor cable unplugged"); }
  static vita::Contract contract() {
    return vita::Contract("test.throws_ctor", vita::Kind::sensor, "constructor throws");
  }
};
}  // namespace

VITA_PLUGIN(ThrowsCtor)
