// The exception of type E that `read` throws; the test fails if it throws none.
#pragma once

#include <catch2/catch.hpp>

#include <functional>
#include <stdexcept>

namespace vita::test {

template <typename E>
E thrown(const std::function<void()>& read) {
  try {
    read();
  } catch (const E& e) {
    return e;
  }
  FAIL("no exception of the expected type thrown");
  throw std::logic_error("unreachable");
}

}  // namespace vita::test
