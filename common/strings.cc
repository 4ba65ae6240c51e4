#include "common/strings.h"

#include <cstdarg>
#include <cstdio>
#include <stdexcept>

namespace scm {

std::string Format(const char* format, ...) {
  // Measure first, then write into a string of exactly that size: a va_list
  // can be walked only once, so the measuring pass uses a copy.
  va_list args;
  va_start(args, format);
  va_list measure;
  va_copy(measure, args);
  const int size = std::vsnprintf(nullptr, 0, format, measure);
  va_end(measure);
  if (size < 0) {
    va_end(args);
    throw std::runtime_error(std::string("Format: encoding error in \"") +
                             format + "\"");
  }
  std::string out(static_cast<size_t>(size), '\0');
  // The string's buffer holds size + 1 characters (C++11 guarantees the
  // terminating null), so vsnprintf may write its null there.
  std::vsnprintf(out.data(), out.size() + 1, format, args);
  va_end(args);
  return out;
}

}  // namespace scm
