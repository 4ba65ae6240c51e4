#pragma once

#include <string>

namespace scm {

// printf-style formatting into a std::string, the one way the code formats
// numbers into text. The result is never truncated, however long.
// `format` is a printf format string; the compiler checks the arguments
// against it. Throws std::runtime_error if the C library reports an encoding
// error.
std::string Format(const char* format, ...)
    __attribute__((format(printf, 1, 2)));

}  // namespace scm
