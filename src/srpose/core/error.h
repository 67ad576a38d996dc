// Errors: every runtime input failure throws srpose::Error with a message that names the
// offending file, key or value. The CLI turns it into one line on stderr and exit status 1.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace srpose {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// Usage errors (bad flags) exit with status 2 instead of 1.
class UsageError : public Error {
 public:
  explicit UsageError(const std::string& message) : Error(message) {}
};

namespace internal {
template <typename... Args>
std::string Concat(const Args&... args) {
  std::ostringstream out;
  (out << ... << args);
  return out.str();
}
}  // namespace internal

}  // namespace srpose

// Throws srpose::Error built from the streamed arguments when cond is false. Not an assert:
// it stays in Release builds and is meant for data.
#define SRPOSE_CHECK(cond, ...)                                    \
  do {                                                             \
    if (!(cond)) throw ::srpose::Error(::srpose::internal::Concat(__VA_ARGS__)); \
  } while (false)

#define SRPOSE_FAIL(...) throw ::srpose::Error(::srpose::internal::Concat(__VA_ARGS__))
