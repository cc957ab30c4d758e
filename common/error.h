#pragma once
// The three kinds of failure (docs/architecture.md, "Errors"):
//  1. bad user input: throw UserError with a message a person can act on (CLI exit 2);
//  2. numerical failure: recorded in a stage summary, never thrown past a stage;
//  3. broken internal invariant: GRAIN_CHECK aborts with file and line.
#include <stdexcept>
#include <string>

namespace grain {

// Bad input from a person: a config key, a file, a command-line value. The message names
// the thing and what would be valid.
class UserError : public std::runtime_error {
 public:
  explicit UserError(const std::string& message) : std::runtime_error(message) {}
};

[[noreturn]] void CheckFailed(const char* condition, const char* file, int line);

}  // namespace grain

// Aborts when an internal invariant does not hold; never used for user input.
#define GRAIN_CHECK(condition)                                              \
  do {                                                                      \
    if (!(condition)) ::grain::CheckFailed(#condition, __FILE__, __LINE__); \
  } while (false)
