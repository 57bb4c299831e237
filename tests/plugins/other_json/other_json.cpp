// A plugin whose nlohmann-json says it is another minor version than the host's. nlohmann's
// headers come first and set their version macros; the minor is then changed before any SDK
// header, so VITA_BUILD_ID (abi.hpp, expanded in VITA_PLUGIN's descriptor) reads the other
// number exactly as it would from another release's headers. The code is otherwise a valid
// plugin: only the build id can make the host refuse it.
#include <nlohmann/json.hpp>

#if NLOHMANN_JSON_VERSION_MINOR == 10
#define VITA_TEST_OTHER_MINOR 9
#else
#define VITA_TEST_OTHER_MINOR 10
#endif
#undef NLOHMANN_JSON_VERSION_MINOR
#define NLOHMANN_JSON_VERSION_MINOR VITA_TEST_OTHER_MINOR

#include <vita/vita.hpp>

namespace {

class OtherJson final : public vita::Node {
 public:
  static vita::Contract contract() {
    return vita::Contract("test.other_json", vita::Kind::utility, "Built with another nlohmann-json (a test fixture)");
  }
};

}  // namespace

VITA_PLUGIN(OtherJson)
