// Where in which file something is wrong, and what was expected: the currency of validation.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace vita::core {

struct SourceLoc {
  std::string file;  // as given (absolute after include resolution)
  int line = 0;      // 1-based; 0 when unknown
  int column = 0;
};

struct Diagnostic {
  SourceLoc loc;
  std::string key;      // dotted key path, e.g. "node[mic].params.rate"
  std::string message;  // what is wrong and what was expected

  // "file:line:column: error: key: message" (missing parts left out).
  std::string str() const;
};

using Diagnostics = std::vector<Diagnostic>;

// Thrown where a single error ends an operation (a refused plugin library, a bad --set).
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

}  // namespace vita::core
