// A library from a future SDK: right magic, other ABI version. Only the two fixed leading
// fields exist here, so a host that reads anything past abi_version before refusing would
// read beyond the object (caught by ASan) or follow garbage.
#include <vita/abi.hpp>

#include <cstdint>

namespace {
struct FutureDescriptor {
  std::uint32_t magic;
  std::uint32_t abi_version;
};
const FutureDescriptor descriptor{VITA_PLUGIN_MAGIC, 999u};
}  // namespace

extern "C" VITA_EXPORT const vita::PluginDescriptor* vita_plugin_entry() {
  return reinterpret_cast<const vita::PluginDescriptor*>(&descriptor);
}
