// A correct plugin in a file renamed after it was built: the file says test.wrong_name,
// the contract says test.other.
#include <vita/plugin.hpp>

namespace {
class Other : public vita::Node {
 public:
  static vita::Contract contract() {
    return vita::Contract("test.other", vita::Kind::utility, "contract name differs from file name");
  }
};
}  // namespace

VITA_PLUGIN(Other)
