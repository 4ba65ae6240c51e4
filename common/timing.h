#pragma once

// Wall-clock timing of stages (detector, builder, tools).

#include <chrono>

namespace scm::timing {

using Clock = std::chrono::steady_clock;

// Milliseconds since `since`.
inline double Ms(Clock::time_point since) {
  return std::chrono::duration<double, std::milli>(Clock::now() - since)
      .count();
}

}  // namespace scm::timing
