#include "tests/legacy_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <vector>

#include "common/crc32.h"
#include "common/model_sections.h"

namespace scm::test {
namespace {

using model_sections::Section;

template <typename T>
void Put(std::string* out, T v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

float SignNotZero(float v) { return v < 0 ? -1.f : 1.f; }

// Version 2's octahedral direction (docs/model_format.md).
std::array<int16_t, 2> EncodeOctahedral(const Eigen::Vector3f& d) {
  const float l1 = std::abs(d.x()) + std::abs(d.y()) + std::abs(d.z());
  float u = l1 > 0 ? d.x() / l1 : 0, v = l1 > 0 ? d.y() / l1 : 0;
  if (l1 > 0 && d.z() < 0) {
    const float fu = (1 - std::abs(v)) * SignNotZero(u);
    v = (1 - std::abs(u)) * SignNotZero(v);
    u = fu;
  }
  auto q = [](float x) {
    return static_cast<int16_t>(std::lround(std::clamp(x, -1.f, 1.f) * 32767));
  };
  return {q(u), q(v)};
}

uint16_t Saturate16(double v) {
  return static_cast<uint16_t>(std::clamp<double>(
      std::round(v), 0, std::numeric_limits<uint16_t>::max()));
}

// STAT of versions 1 (12 bytes a point) and 2 (8 bytes, last byte 0).
std::string LegacyStats(const ObjectModel& model, uint32_t version) {
  std::string stat;
  for (const PointStats& s : model.stats) {
    if (version >= 2) {
      Put<uint16_t>(&stat, Saturate16(s.track_length));
      Put<uint16_t>(&stat, Saturate16(1000.0 * s.reproj_error_px));
    } else {
      Put<uint32_t>(&stat, s.track_length);
      Put<float>(&stat, s.reproj_error_px);
    }
    for (uint8_t c : s.rgb) Put<uint8_t>(&stat, c);
    Put<uint8_t>(&stat, 0);
  }
  return stat;
}

// VIEW of versions 1 (20 bytes a view) and 2 (10 bytes).
std::string LegacyViews(const ObjectModel& model, uint32_t version) {
  std::string view;
  for (const ModelView& v : model.views) {
    Put<uint32_t>(&view, v.point_index);
    if (version >= 2) {
      for (int16_t q : EncodeOctahedral(v.direction)) Put<int16_t>(&view, q);
      Put<uint16_t>(&view, static_cast<uint16_t>(v.camera_index));
    } else {
      for (int k = 0; k < 3; ++k) Put<float>(&view, v.direction[k]);
      Put<uint32_t>(&view, v.camera_index);
    }
  }
  return view;
}

// Rewrites the version field of a file the library assembled, and the
// checksum of the header and section table that covers it.
std::string SetVersion(std::string bytes, uint32_t version) {
  std::memcpy(&bytes[8], &version, 4);
  uint32_t count;
  std::memcpy(&count, &bytes[12], 4);
  const size_t table_end = model_sections::kFixedHeaderBytes +
                           count * model_sections::kSectionEntryBytes;
  const uint32_t crc = Crc32(bytes.data(), table_end);
  std::memcpy(&bytes[table_end], &crc, 4);
  return bytes;
}

}  // namespace

std::string SerializeLegacyModel(const ObjectModel& model, uint32_t version) {
  if (version < 1 || version > 3)
    throw std::invalid_argument("legacy model: no format version " +
                                std::to_string(version));
  if (model.quantizer.rotated())
    throw std::invalid_argument("legacy model: format version " +
                                std::to_string(version) +
                                " cannot store rotated (opq) descriptors");
  // Version 3 has version 4's layout.
  if (version == 3) return SetVersion(SerializeModel(model), 3);
  model.Check();
  if (version == 1 && !model.quantizer.empty())
    throw std::invalid_argument(
        "legacy model: format version 1 cannot store product-quantized "
        "descriptors");
  if (version >= 2 && model.cameras.size() > 65535)
    throw std::invalid_argument("legacy model: more than 65535 cameras");
  using namespace model_sections;
  std::vector<Section> sections;
  sections.push_back({"HEAD", EncodeHead(model)});
  sections.push_back({"PNTS", EncodePoints(model)});
  sections.push_back({"STAT", LegacyStats(model, version)});
  for (Section& s : EncodeDescriptorSections(model))
    sections.push_back(std::move(s));
  sections.push_back({"VIEW", LegacyViews(model, version)});
  sections.push_back({"CAMS", EncodeCameras(model)});
  return SetVersion(AssembleFile(sections, model.name), version);
}

}  // namespace scm::test
