#include "vita_rupture/synth.hpp"
namespace vita::rupture {
std::vector<Recording> synthesize(const SynthOptions&) { return {}; }
std::size_t write_synthetic(const SynthOptions&, const std::filesystem::path&) { return 0; }
}  // namespace vita::rupture
