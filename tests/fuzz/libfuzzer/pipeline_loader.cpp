// libFuzzer harness for the pipeline loader and validator, built only with clang (see
// tests/CMakeLists.txt) and run by hand; the seeded loop in tests/fuzz is the one CTest runs.
//
//   cmake -S . -B build-clang -G Ninja -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14 \
//     -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined" \
//     -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined"
//   cmake --build build-clang --target fuzz_pipeline_loader
//   mkdir corpus && cp configs/pipelines/*.toml configs/parts/*.toml tests/fixtures/fuzz/pipeline/*.toml corpus/
//   build-clang/bin/fuzz_pipeline_loader -max_len=100000 -timeout=20 -max_total_time=300 corpus
//
// (fuzzer-no-link instruments the core too, so libFuzzer sees the loader's coverage.)
//
// An input is one pipeline file in the temporary directory; its includes resolve from there.
#include <vita/core/pipeline_loader.hpp>
#include <vita/core/plugin_registry.hpp>
#include <vita/core/validator.hpp>

#include <unistd.h>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

const std::filesystem::path& input_file() {
  static const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("vita-libfuzzer-" + std::to_string(::getpid()) + ".toml");
  return file;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  {
    std::ofstream out(input_file(), std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  static vita::core::PluginRegistry registry;  // no plugins: the loader and the format's checks
  auto loaded = vita::core::load_pipeline(input_file());
  auto validated = vita::core::validate(loaded.spec, registry);
  for (const auto* list : {&loaded.errors, &validated.errors})
    for (const auto& d : *list)
      if (d.loc.file.empty() || d.message.empty()) std::abort();  // every error names its file
  return 0;
}
