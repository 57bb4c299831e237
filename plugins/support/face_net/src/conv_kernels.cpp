// The runtime choice of convolution kernels (conv_kernels.hpp). Baseline ISA, like the rest
// of the library: only conv_kernels_avx2.cpp holds AVX code.
#include "vita_face_net/conv_kernels.hpp"

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

namespace vita::face_net::kernels {

namespace {

constexpr int kUnset = -1;
std::atomic<int> g_active{kUnset};

}  // namespace

void pack_panels(const float* b, int n, int p0, int depth, int width, float* packed) {
  const int panels = (n + width - 1) / width;
  for (int panel = 0; panel < panels; ++panel) {
    const int j0 = panel * width;
    const int columns = n - j0 < width ? n - j0 : width;
    float* dst = packed + static_cast<std::size_t>(panel) * depth * width;
    for (int p = 0; p < depth; ++p) {
      std::memcpy(dst + static_cast<std::size_t>(p) * width, b + static_cast<std::size_t>(p0 + p) * n + j0,
                  sizeof(float) * static_cast<std::size_t>(columns));
      for (int j = columns; j < width; ++j) dst[static_cast<std::size_t>(p) * width + j] = 0.0f;
    }
  }
}

Isa isa_from_setting(const std::string& value) {
  const Isa detected = detected_isa();
  auto at_most = [detected](Isa wanted) { return wanted < detected ? wanted : detected; };
  if (value.empty() || value == "auto") return detected;
  if (value == "generic") return Isa::generic;
  if (value == "avx2_fma") return at_most(Isa::avx2_fma);
  if (value == "avx512") return at_most(Isa::avx512);
  throw std::invalid_argument("VITA_FACE_KERNELS: unknown value '" + value +
                              "' (expected auto, generic, avx2_fma or avx512)");
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::avx512: return "avx512";
    case Isa::avx2_fma: return "avx2_fma";
    case Isa::generic: break;
  }
  return "generic";
}

Isa detected_isa() {
#if defined(VITA_FACE_AVX2_KERNELS)
  // libgcc's CPU detection reports AVX2 and AVX-512 only when the OS has enabled their
  // register state (XGETBV), so a kernel that passes this cannot fault on a CPU or VM that
  // hides them.
  static const Isa detected = [] {
    if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) return Isa::generic;
    return __builtin_cpu_supports("avx512f") ? Isa::avx512 : Isa::avx2_fma;
  }();
  return detected;
#else
  return Isa::generic;
#endif
}

Isa active_isa() {
  int current = g_active.load(std::memory_order_relaxed);
  if (current == kUnset) {
    const char* setting = std::getenv("VITA_FACE_KERNELS");
    current = static_cast<int>(isa_from_setting(setting ? setting : ""));
    int expected = kUnset;
    // A concurrent set_active_isa wins over the environment.
    if (!g_active.compare_exchange_strong(expected, current)) current = expected;
  }
  return static_cast<Isa>(current);
}

void set_active_isa(Isa isa) {
  if (isa > detected_isa())
    throw std::invalid_argument(std::string("set_active_isa: this CPU cannot run the ") + isa_name(isa) +
                                " kernels (it has " + isa_name(detected_isa()) + ")");
  g_active.store(static_cast<int>(isa), std::memory_order_relaxed);
}

}  // namespace vita::face_net::kernels
