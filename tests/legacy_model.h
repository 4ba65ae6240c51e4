#pragma once

#include <cstdint>
#include <string>

#include "common/model.h"

namespace scm::test {

// Test fixture: a model serialized in one of the older formats 1, 2 or 3,
// which the library still reads but no longer writes, so that tests and
// the fuzz seed corpus can keep exercising those readers. Sections that
// did not change (HEAD, PNTS, DESC, PQCB, PQCD, CAMS) come from the
// library's own encoders; STAT and VIEW are written here in the old
// layouts (docs/model_format.md). Version 1 holds only 128-byte
// descriptors, versions 1 and 2 any view directions (version 2 rounds them
// to octahedral int16) and no rotated quantizer; version 3 is version 4
// without a rotated quantizer. Throws std::invalid_argument for a model the
// version cannot hold.
std::string SerializeLegacyModel(const ObjectModel& model, uint32_t version);

}  // namespace scm::test
