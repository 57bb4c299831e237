// Shared by the loader and validator tests: pipeline files written to a fresh directory so
// that every test sees the line numbers it asserts, and lookups into a list of diagnostics.
#pragma once

#include <vita/core/diagnostics.hpp>
#include <vita_test/temp_dir.hpp>

#include <unistd.h>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace vita::test {

inline std::string dump(const core::Diagnostics& errors) {
  std::string out;
  for (const auto& e : errors) out += e.str() + "\n";
  return out;
}

// The one diagnostic whose key is `key`; null when there is none.
inline const core::Diagnostic* with_key(const core::Diagnostics& errors, std::string_view key) {
  for (const auto& e : errors)
    if (e.key == key) return &e;
  return nullptr;
}

inline bool ends_with(const std::string& s, std::string_view tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace vita::test

// Checks one diagnostic: file name, line, key and a fragment of the message; prints every
// diagnostic on failure so a wrong key or line is easy to see.
#define CHECK_DIAG(errors, KEY, FILE_NAME, LINE, TEXT)                                               \
  do {                                                                                               \
    INFO(::vita::test::dump(errors));                                                                \
    const ::vita::core::Diagnostic* d_ = ::vita::test::with_key(errors, KEY);                        \
    REQUIRE(d_ != nullptr);                                                                          \
    CHECK(::vita::test::ends_with(d_->loc.file, FILE_NAME));                                         \
    CHECK(d_->loc.line == (LINE));                                                                   \
    CHECK(d_->message.find(TEXT) != std::string::npos);                                              \
    CHECK(d_->str().find(std::string(FILE_NAME) + ":" + std::to_string(LINE)) != std::string::npos); \
  } while (0)
