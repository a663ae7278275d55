/// @file tool_args.h
/// @brief What the command-line tools' libraries share: the error of a command line that cannot run.
#pragma once

#include <stdexcept>

namespace til {
namespace pipeline {

/// A command line the tool cannot run: the message tells the user what to change (the command exits 2).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace pipeline
}  // namespace til
