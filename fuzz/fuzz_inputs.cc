#include "fuzz/fuzz_inputs.h"

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "builder/colmap_database.h"
#include "builder/colmap_model.h"
#include "common/camera.h"
#include "common/crc32.h"
#include "common/model.h"

namespace scm::fuzz {
namespace {

// docs/model_format.md: the fixed header and a section-table entry.
constexpr size_t kFixedHeader = 16;
constexpr size_t kSectionEntry = 24;
constexpr uint32_t kMaxSections = 32;

template <typename T>
T Get(const std::string& s, size_t at) {
  T v;
  std::memcpy(&v, s.data() + at, sizeof(T));
  return v;
}
template <typename T>
void Set(std::string* s, size_t at, T v) {
  std::memcpy(s->data() + at, &v, sizeof(T));
}

}  // namespace

void FixModelChecksums(std::string* bytes) {
  if (bytes->size() < kFixedHeader) return;
  const uint32_t n = Get<uint32_t>(*bytes, 12);
  if (n > kMaxSections) return;
  const size_t table_end = kFixedHeader + n * kSectionEntry;
  if (bytes->size() < table_end + 4) return;
  for (uint32_t i = 0; i < n; ++i) {
    const size_t e = kFixedHeader + i * kSectionEntry;
    const uint64_t offset = Get<uint64_t>(*bytes, e + 8);
    const uint64_t size = Get<uint64_t>(*bytes, e + 16);
    if (offset > bytes->size() || size > bytes->size() - offset) continue;
    Set<uint32_t>(bytes, e + 4, Crc32(bytes->data() + offset, size));
  }
  Set<uint32_t>(bytes, table_end, Crc32(bytes->data(), table_end));
}

std::string PackColmapModel(const std::string& cameras,
                            const std::string& images,
                            const std::string& points) {
  std::string out;
  for (const std::string* part : {&cameras, &images, &points}) {
    const uint32_t n = static_cast<uint32_t>(part->size());
    out.append(reinterpret_cast<const char*>(&n), 4);
    out += *part;
  }
  return out;
}

void ReadModelInput(const std::string& data) {
  try {
    ParseModel(data, "fuzz.scm");
  } catch (const std::runtime_error&) {
  }
  std::string fixed = data;
  FixModelChecksums(&fixed);
  ParseModel(fixed, "fuzz.scm");
}

void ReadCalibrationInput(const std::string& data) {
  // A camera's calibration, or (without its camera_matrix) a stereo rig's.
  if (data.find("camera_matrix") != std::string::npos) {
    ParseCalibration(data, "fuzz.yaml");
  } else {
    ParseStereoCalibration(data, "fuzz.yaml");
  }
}

void ReadColmapModelInput(const std::string& data) {
  std::string parts[3];
  size_t at = 0;
  for (std::string& part : parts) {
    uint32_t n = 0;
    if (data.size() - at >= 4) {
      std::memcpy(&n, data.data() + at, 4);
      at += 4;
    } else {
      at = data.size();
    }
    const size_t take = std::min<size_t>(n, data.size() - at);
    part = data.substr(at, take);
    at += take;
  }
  ParseColmapBinaryModel(parts[0], parts[1], parts[2], "fuzz_model");
}

void ReadColmapDatabaseInput(const std::string& data,
                             const std::string& scratch_dir) {
  const std::string path =
      scratch_dir + "/fuzz_" + std::to_string(getpid()) + ".db";
  std::filesystem::remove(path);
  std::filesystem::remove(path + "-journal");
  std::ofstream(path, std::ios::binary) << data;
  const ColmapDatabase db(path);
  db.ReadCameras();
  const std::vector<ColmapImageRow> images = db.ReadImages();
  for (size_t i = 0; i < images.size() && i < 64; ++i) {
    db.ReadKeypoints(images[i].image_id);
    db.ReadDescriptors(images[i].image_id);
    if (i > 0) db.ReadMatches(images[i - 1].image_id, images[i].image_id);
  }
  db.ReadTwoViewGeometries();
}

void ReadInput(const std::string& target, const std::string& data,
               const std::string& scratch_dir) {
  if (target == "model") {
    ReadModelInput(data);
  } else if (target == "calibration") {
    ReadCalibrationInput(data);
  } else if (target == "colmap_model") {
    ReadColmapModelInput(data);
  } else if (target == "colmap_database") {
    ReadColmapDatabaseInput(data, scratch_dir);
  } else {
    throw std::invalid_argument("no fuzz target '" + target + "'");
  }
}

}  // namespace scm::fuzz
