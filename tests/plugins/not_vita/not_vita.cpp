// Another framework that happens to use the same entry symbol name: its struct has nothing
// in common with PluginDescriptor beyond being 8 bytes or more.
#include <vita/abi.hpp>

#include <cstdint>

namespace {
struct ForeignInfo {
  std::uint32_t tag;
  std::uint32_t flags;
};
const ForeignInfo info{0xDEADBEEFu, 7u};
}  // namespace

extern "C" VITA_EXPORT const vita::PluginDescriptor* vita_plugin_entry() {
  return reinterpret_cast<const vita::PluginDescriptor*>(&info);
}
