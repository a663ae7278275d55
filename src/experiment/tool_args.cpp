/// @file tool_args.cpp
/// @brief The tools' shared parsing of numeric command-line values.
#include "toa_imu_localization/experiment/tool_args.h"

#include <cmath>
#include <cstdlib>

namespace til {
namespace pipeline {

double numberArg(const std::string& flag, const std::string& value) {
  char* end = nullptr;
  const double x = std::strtod(value.c_str(), &end);
  if (value.empty() || *end != '\0' || !std::isfinite(x)) throw UsageError(flag + " needs a number, got '" + value + "'");
  return x;
}

long integerArg(const std::string& flag, const std::string& value, long lo, long hi) {
  char* end = nullptr;
  const long x = std::strtol(value.c_str(), &end, 10);
  if (value.empty() || *end != '\0' || x < lo || x > hi)
    throw UsageError(flag + " expects an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got '" +
                     value + "'");
  return x;
}

}  // namespace pipeline
}  // namespace til
