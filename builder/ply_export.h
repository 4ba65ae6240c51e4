#pragma once

#include <string>

#include "common/model.h"

namespace scm {

// Writes the model's points as an ASCII PLY (x y z, red green blue, and the
// first representative's view vector as the normal nx ny nz), which MeshLab
// and CloudCompare open directly. Written atomically.
void WritePly(const std::string& path, const ObjectModel& model);

}  // namespace scm
