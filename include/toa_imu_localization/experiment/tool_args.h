/// @file tool_args.h
/// @brief What the command-line tools' libraries share: the error of a command line that cannot run.
#pragma once

#include <stdexcept>
#include <string>

namespace til {
namespace pipeline {

/// A command line the tool cannot run: the message tells the user what to change (the command exits 2).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The finite number VALUE given after FLAG; UsageError naming both otherwise.
double numberArg(const std::string& flag, const std::string& value);
/// The integer VALUE given after FLAG, in lo..hi; UsageError naming both otherwise.
long integerArg(const std::string& flag, const std::string& value, long lo, long hi);

}  // namespace pipeline
}  // namespace til
