#pragma once

#include <string>

namespace scm::fuzz {

// The fuzz targets' names, as their corpus folders are called.
inline constexpr const char* kTargets[] = {"model", "calibration",
                                           "colmap_model", "colmap_database"};

// Writes a seed corpus of valid inputs for every target into
// `dir/<target>/`: small models (with and without points), calibration
// files in YAML, XML and JSON, a COLMAP binary model written by the pinned
// `colmap model_converter`, and a COLMAP database written by the project's
// database code. Returns the number of files written. Throws
// std::runtime_error (e.g. when colmap is missing).
int WriteSeedCorpus(const std::string& dir);

}  // namespace scm::fuzz
