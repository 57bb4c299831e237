// An `event` message as a node would publish it, for tests and benchmarks that hand one to a
// node's handlers directly.
#pragma once

#include <vita/messages.hpp>

#include <nlohmann/json.hpp>

#include <string>

namespace vita::test {

inline vita::Message event_message(const std::string& label, nlohmann::json data) {
  vita::msg::Event e;
  e.label = label;
  e.data = std::move(data);
  return e.to_message();
}

}  // namespace vita::test
