#pragma once

// The stages of the `.scm` reader and writer (common/model.h), one function
// per section, exposed so that tests can run each alone and build files of
// the older versions the reader still accepts (tests/legacy_model.h). Not
// installed: the file's only interface is SerializeModel / ParseModel.
// docs/model_format.md is the specification.

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "common/model.h"

namespace scm::model_sections {

// A problem of a file, without the file's name (ParseModel adds it).
class FormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

constexpr size_t kFixedHeaderBytes = 16;   // magic, version, section count
constexpr size_t kSectionEntryBytes = 24;  // tag, crc32, offset, size
constexpr uint32_t kMaxSections = 32;

// One section of a file: its four-character tag and its payload.
struct Section {
  std::string tag;
  std::string payload;
};

// ---------------------------------------------------------------------------
// Writing: the current version (kModelFormatVersion) only.

// Throws std::invalid_argument unless the model is consistent
// (ObjectModel::Check) and the format can hold it: views grouped by point in
// point order, at most 255 per point, each direction within 0.01 degrees of
// the direction to its camera (the format stores only the camera), at most
// 65535 cameras (uint16 index). std::runtime_error on a big-endian host.
void CheckWritable(const ObjectModel& model);

// Payloads of the sections, each from the model alone (CheckWritable first).
std::string EncodeHead(const ObjectModel& model);     // HEAD: JSON
std::string EncodePoints(const ObjectModel& model);   // PNTS: N x 3 float32
std::string EncodeStats(const ObjectModel& model);    // STAT: N x 8 bytes
std::string EncodeViews(const ObjectModel& model);    // VIEW: M x uint16
std::string EncodeCameras(const ObjectModel& model);  // CAMS: JSON
// DESC for 128-byte rows; else [PQRT,] PQCB, PQCD.
std::vector<Section> EncodeDescriptorSections(const ObjectModel& model);

// The file: magic, kModelFormatVersion, the section table and its CRC, then
// the payloads at multiples of 8. Throws std::runtime_error naming
// `model_name` when the file would exceed kMaxModelBytes.
std::string AssembleFile(const std::vector<Section>& sections,
                         const std::string& model_name);

// ---------------------------------------------------------------------------
// Reading: every version from 1 to kModelFormatVersion. Each stage throws
// FormatError naming what is wrong.

// Checks the size limit, the fixed header's size and the magic; returns the
// format version (1..kModelFormatVersion).
uint32_t ReadFixedHeader(std::string_view bytes);

// The section table, read and checked (count, CRC, every section inside
// the file); payloads are checksummed when they are asked for. `bytes`
// has passed ReadFixedHeader and must outlive the table.
class SectionTable {
 public:
  explicit SectionTable(std::string_view bytes);
  // The payload of `tag` after its CRC is checked; FormatError when the
  // section is missing or its checksum is wrong.
  std::string_view Payload(const std::string& tag) const;
  bool Has(const std::string& tag) const { return entries_.count(tag) > 0; }

 private:
  struct Entry {
    uint32_t crc;
    uint64_t offset, size;
  };
  std::string_view bytes_;
  std::map<std::string, Entry> entries_;
};

// How a version lays out the per-point and per-view records.
struct RecordLayout {
  bool compact = false;         // Version 2 and later: 8-byte STAT records.
  bool implicit_views = false;  // Version 3 and later: VIEW is the camera.
  size_t stat_bytes = 0;
  size_t view_bytes = 0;
};
RecordLayout LayoutOfVersion(uint32_t version);

// The header's counts and descriptor code (the rest goes into the model).
struct HeadCounts {
  size_t num_points = 0, num_views = 0, num_cameras = 0;
  std::string descriptor_code = "u8";
};
// Parses HEAD into `model`'s name, units, scale source, feature options,
// descriptor kind, bounding box and source.
HeadCounts ParseHead(std::string_view payload, ObjectModel* model);

// PNTS's and STAT's sizes against the point count.
void CheckPointRecordSizes(std::string_view pnts, std::string_view stat,
                           const RecordLayout& layout, size_t num_points);
// VIEW's size against the view count.
void CheckViewRecordSize(std::string_view view, const RecordLayout& layout,
                         size_t num_views);

// The descriptor sections, their sizes checked against the counts: DESC,
// or PQCB and PQCD (and PQRT for a rotated code), in which case
// `quantizer`'s shape (subspaces, centroids, dims) is set from them.
struct DescriptorPayloads {
  std::string_view desc, book, codes, rot;
};
DescriptorPayloads ReadDescriptorShape(const SectionTable& table,
                                       uint32_t version,
                                       const HeadCounts& counts,
                                       ProductQuantizer* quantizer);

// Points and their statistics (sizes checked by the caller).
void DecodePointsAndStats(std::string_view pnts, std::string_view stat,
                          const RecordLayout& layout, size_t num_points,
                          ObjectModel* model);
// The descriptors (and the quantizer's codebook, rotation and codes);
// `model->quantizer` holds the shape from ReadDescriptorShape.
void DecodeDescriptorPayloads(const DescriptorPayloads& payloads,
                              size_t num_views, ObjectModel* model);
// The CAMS table: `num_cameras` cameras with valid intrinsics.
std::vector<ModelCamera> DecodeCameras(std::string_view cams,
                                       size_t num_cameras);
// Versions 3 and later: each point's views follow in point order, as many as
// its STAT record counts, and look at their camera's centre.
std::vector<ModelView> DecodeImplicitViews(
    std::string_view view, std::string_view stat, const RecordLayout& layout,
    size_t num_views, const std::vector<Eigen::Vector3f>& points,
    const std::vector<ModelCamera>& cameras);
// Versions 1 and 2: each record holds its point, direction and camera.
std::vector<ModelView> DecodeExplicitViews(std::string_view view,
                                           const RecordLayout& layout,
                                           size_t num_views);

// A version 2 view direction: the unit vector of an octahedral pair of
// int16 (docs/model_format.md); every pair decodes to a unit vector.
Eigen::Vector3f DecodeOctahedral(int16_t u, int16_t v);

}  // namespace scm::model_sections
