// expectErrorWith<E>(fn, needles): fn must throw E, and E's message must contain every needle (file names, line
// numbers, the value): the tests' one check of "a clear error naming the file, the line and the value".
#pragma once

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace til {
namespace testing {

template <typename E, typename Fn>
void expectErrorWith(Fn fn, const std::vector<std::string>& needles) {
  try {
    fn();
    ADD_FAILURE() << "nothing thrown";
  } catch (const E& e) {
    for (const auto& n : needles) EXPECT_NE(std::string(e.what()).find(n), std::string::npos) << e.what() << " / " << n;
  }
}

}  // namespace testing
}  // namespace til
