// The plugin boundary. Everything a host needs to decide whether a shared library is a VITA
// plugin it can use is in the first two fields of PluginDescriptor, which never move: a
// host reads `magic` and `abi_version` before it touches anything else, so a library built
// against another SDK is refused with a message instead of crashing the host.
#pragma once

#include <vita/version.hpp>  // VITA_SDK_VERSION, generated from the project's version

// The libraries whose types cross the boundary (nlohmann::json in Contract and Params,
// spdlog::logger from Context::log(), Eigen vectors in messages): their versions are part of
// VITA_BUILD_ID, read here from their own headers.
#include <spdlog/version.h>
#include <Eigen/Core>
#include <nlohmann/json_fwd.hpp>

#include <cstddef>
#include <cstdint>

// Bump when any type that crosses the boundary (Contract, Node, Context, Message, TreeLeaf,
// PluginDescriptor) changes layout or virtual table.
// 2: Message::body is a vita::Body (MessagePack bytes, JSON on request), not a nlohmann::json.
// 3: Context::stop_reason(); ServiceSpec gains `accepts` and `returns` (FieldValues): the
//    values of one request field a service serves, and of one reply field it can return.
// 4: Context::stop_token(); Params carries data_dir(); Kind::moderation.
#define VITA_ABI_VERSION 4u
#define VITA_PLUGIN_MAGIC 0x41544956u  // "VITA" little-endian
#define VITA_ENTRY_SYMBOL "vita_plugin_entry"

#if defined(_WIN32)
#define VITA_EXPORT __declspec(dllexport)
#else
#define VITA_EXPORT __attribute__((visibility("default")))
#endif

// C++ types cross the boundary, so host and plugin must agree on the C++ standard library ABI
// and on the version of every library whose types they hand each other. A host refuses a
// plugin whose build id differs from its own and names both.
#if defined(__GLIBCXX__)
#define VITA_BUILD_ID_STDLIB "libstdc++/cxx11abi=" VITA_STR2(_GLIBCXX_USE_CXX11_ABI)
#elif defined(_LIBCPP_VERSION)
#define VITA_BUILD_ID_STDLIB "libc++/" VITA_STR2(_LIBCPP_ABI_VERSION)
#else
#define VITA_BUILD_ID_STDLIB "unknown"
#endif
#define VITA_BUILD_ID  \
  VITA_BUILD_ID_STDLIB \
  " nlohmann_json=" VITA_STR2(NLOHMANN_JSON_VERSION_MAJOR) "." VITA_STR2(NLOHMANN_JSON_VERSION_MINOR) "." \
      VITA_STR2(NLOHMANN_JSON_VERSION_PATCH)                                                              \
  " spdlog=" VITA_STR2(SPDLOG_VER_MAJOR) "." VITA_STR2(SPDLOG_VER_MINOR) "." VITA_STR2(SPDLOG_VER_PATCH)  \
  " eigen=" VITA_STR2(EIGEN_WORLD_VERSION) "." VITA_STR2(EIGEN_MAJOR_VERSION) "." VITA_STR2(EIGEN_MINOR_VERSION)
#define VITA_STR1(x) #x
#define VITA_STR2(x) VITA_STR1(x)

namespace vita {

struct Contract;
class Node;
struct LeafType;

struct PluginDescriptor {
  std::uint32_t magic;        // VITA_PLUGIN_MAGIC
  std::uint32_t abi_version;  // VITA_ABI_VERSION the plugin was built with
  const char* sdk_version;    // VITA_SDK_VERSION, for messages only
  const char* build_id;       // VITA_BUILD_ID, must equal the host's
  const Contract* contract;   // static description of the node this library provides
  Node* (*create)();          // null when the library only provides tree leaves
  void (*destroy)(Node*);
  const LeafType* leaves;  // further behaviour-tree leaf types, may be null
  std::size_t leaf_count;
};

}  // namespace vita

extern "C" {
using vita_entry_fn = const vita::PluginDescriptor*();
}
