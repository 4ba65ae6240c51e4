#include "common/model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <stdexcept>

#include "common/crc32.h"
#include "common/file_util.h"

namespace scm {
namespace {

// PNG-style magic: a non-ASCII first byte and CR LF / ^Z / LF catch text-mode
// transfers and truncation to text.
constexpr char kMagic[8] = {'\x89', 'S', 'C', 'M', '\r', '\n', '\x1a', '\n'};
constexpr size_t kFixedHeader = 16;   // magic, version, section count
constexpr size_t kSectionEntry = 24;  // tag, crc32, offset, size
constexpr uint32_t kMaxSections = 32;
constexpr size_t kPointBytes = 12;
// Format 1 records; format 2 stores the same fields in fewer bytes.
constexpr size_t kStatBytes = 12;
constexpr size_t kViewBytes = 20;
constexpr size_t kStatBytes2 = 8;
constexpr size_t kViewBytes2 = 10;
// Format 3: a view record is its camera index alone (the point follows from
// the views' order and the per-point counts in STAT, the direction from the
// camera centre).
constexpr size_t kViewBytes3 = 2;
constexpr uint32_t kMaxCameras2 = 65535;      // uint16 camera index
constexpr uint32_t kMaxViewsPerPoint3 = 255;  // uint8 count in STAT
// How far a view's direction may be from the direction to its camera for
// format 3, which stores only the camera.
constexpr double kMaxImplicitDirectionDeg = 0.01;

// Octahedral encoding of a unit vector in two int16 (Meyer et al. 2010):
// the sphere is mapped to the octahedron |x| + |y| + |z| = 1, whose lower
// half is folded over the upper, and the result is flattened onto [-1, 1]^2.
// Any pair decodes to a unit vector; the error is below 0.005 degrees.
float SignNotZero(float v) { return v < 0 ? -1.f : 1.f; }
std::array<int16_t, 2> EncodeDirection(const Eigen::Vector3f& d) {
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
Eigen::Vector3f DecodeDirection(int16_t qu, int16_t qv) {
  float u = std::max(qu / 32767.f, -1.f), v = std::max(qv / 32767.f, -1.f);
  const float z = 1 - std::abs(u) - std::abs(v);
  if (z < 0) {
    const float fu = (1 - std::abs(v)) * SignNotZero(u);
    v = (1 - std::abs(u)) * SignNotZero(v);
    u = fu;
  }
  return Eigen::Vector3f(u, v, z).normalized();
}
template <typename T>
T Saturate(double v) {
  return static_cast<T>(std::clamp<double>(
      std::round(v), 0, static_cast<double>(std::numeric_limits<T>::max())));
}

bool HostIsLittleEndian() {
  const uint16_t one = 1;
  uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

template <typename T>
void Put(std::string* out, T v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <typename T>
T Get(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

nlohmann::json Vec3Json(const Eigen::Vector3f& v) {
  return {v.x(), v.y(), v.z()};
}

nlohmann::json CamerasJson(const std::vector<ModelCamera>& cameras) {
  nlohmann::json list = nlohmann::json::array();
  for (const ModelCamera& c : cameras) {
    const Rigid3d& p = c.cam_from_object;
    const CameraIntrinsics& k = c.intrinsics;
    list.push_back(
        {{"name", c.name},
         {"q_wxyz",
          {p.rotation.w(), p.rotation.x(), p.rotation.y(), p.rotation.z()}},
         {"t", {p.translation.x(), p.translation.y(), p.translation.z()}},
         {"width", k.width},
         {"height", k.height},
         {"fx", k.fx},
         {"fy", k.fy},
         {"cx", k.cx},
         {"cy", k.cy},
         {"distortion", k.distortion}});
  }
  return list;
}

// The unit vector from `point` towards the camera centre (NaN when the
// point is at the centre).
Eigen::Vector3d DirectionToCamera(const ModelCamera& camera,
                                  const Eigen::Vector3f& point) {
  const Eigen::Vector3d d =
      camera.cam_from_object.SourceCentreOfTarget() - point.cast<double>();
  const double n = d.norm();
  return n > 0 ? Eigen::Vector3d(d / n)
               : Eigen::Vector3d::Constant(
                     std::numeric_limits<double>::quiet_NaN());
}

// Format 3 derives the view records' point and direction; refuses a model
// whose views it could not reproduce.
void CheckImplicitViews(const ObjectModel& model) {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("model: " + what +
                                " (format 3 needs this; write format 2)");
  };
  uint32_t run = 0;
  for (size_t i = 0; i < model.views.size(); ++i) {
    const ModelView& v = model.views[i];
    const bool same = i > 0 && model.views[i - 1].point_index == v.point_index;
    if (i > 0 && !same && model.views[i - 1].point_index > v.point_index)
      fail("views are not grouped by point in point order");
    run = same ? run + 1 : 1;
    if (run > kMaxViewsPerPoint3)
      fail("point " + std::to_string(v.point_index) + " has more than " +
           std::to_string(kMaxViewsPerPoint3) + " views");
    const Eigen::Vector3d d = DirectionToCamera(model.cameras[v.camera_index],
                                                model.points[v.point_index]);
    const Eigen::Vector3d stored = v.direction.cast<double>().normalized();
    const double deg =
        std::atan2(d.cross(stored).norm(), d.dot(stored)) * 180 / M_PI;
    if (!(deg <= kMaxImplicitDirectionDeg))
      fail("view " + std::to_string(i) + "'s direction is " +
           std::to_string(deg) + " degrees from the direction to its camera");
  }
}

class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace

std::string DescriptorKindName(DescriptorKind kind) {
  return kind == DescriptorKind::kRootSiftU8 ? "rootsift_u8" : "colmap_sift_u8";
}

void ObjectModel::Check(bool check_decoding) const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("model: " + what);
  };
  if (stats.size() != points.size()) fail("stats and points differ in count");
  if (static_cast<size_t>(descriptors.rows()) != views.size())
    fail("descriptors and views differ in count");
  for (const ModelView& v : views) {
    if (v.point_index >= points.size()) fail("view refers to a missing point");
    if (v.camera_index >= cameras.size())
      fail("view refers to a missing camera");
  }
  for (const auto& p : points) {
    if (!p.allFinite()) fail("non-finite point");
  }
  if (name.size() > 4096) fail("name too long");
  feature_options.Check();
  if (!quantizer.empty()) {
    try {
      quantizer.Check();
    } catch (const std::invalid_argument& e) {
      fail(e.what());
    }
    if (descriptor_codes.size() != views.size() * quantizer.subspaces)
      fail("descriptor codes and views differ in count");
    if (check_decoding && DecodeDescriptors(quantizer, descriptor_codes.data(),
                                            views.size()) != descriptors)
      fail("descriptors differ from the decoding of their codes");
  } else if (!descriptor_codes.empty()) {
    fail("descriptor codes without a quantizer");
  }
}

void QuantizeDescriptors(ObjectModel* model,
                         const ProductQuantizerOptions& options) {
  model->quantizer = TrainProductQuantizer(model->descriptors, options);
  model->descriptor_codes =
      EncodeDescriptors(model->quantizer, model->descriptors);
  model->descriptors =
      DecodeDescriptors(model->quantizer, model->descriptor_codes.data(),
                        static_cast<size_t>(model->descriptors.rows()));
}

std::string DescriptorCodeName(const ObjectModel& model) {
  if (model.quantizer.empty()) return "u8";
  return (model.quantizer.rotated() ? "opq" : "pq") +
         std::to_string(model.quantizer.subspaces);
}

std::string SerializeModel(const ObjectModel& model, uint32_t version) {
  model.Check();
  if (!HostIsLittleEndian())
    throw std::runtime_error("model writer needs a little-endian host");
  if (version < 1 || version > kModelFormatVersion)
    throw std::invalid_argument("model: cannot write format version " +
                                std::to_string(version));
  const bool compact = version >= 2;
  if (!compact && !model.quantizer.empty())
    throw std::invalid_argument(
        "model: format version 1 cannot store product-quantized descriptors");
  if (version < 4 && model.quantizer.rotated())
    throw std::invalid_argument(
        "model: format version " + std::to_string(version) +
        " cannot store rotated (opq) descriptors; write format 4");
  const bool implicit_views = version >= 3;
  if (implicit_views) CheckImplicitViews(model);
  if (compact && model.cameras.size() > kMaxCameras2)
    throw std::invalid_argument("model: more than " +
                                std::to_string(kMaxCameras2) +
                                " training cameras");
  std::vector<std::pair<std::string, std::string>> sections;

  nlohmann::json head;
  head["name"] = model.name;
  head["units"] = model.units;
  head["scale_source"] = model.scale_source;
  head["feature_options"] = FeatureOptionsToJson(model.feature_options);
  head["descriptor_kind"] = DescriptorKindName(model.descriptor_kind);
  const bool quantized = !model.quantizer.empty();
  if (quantized) head["descriptor_code"] = DescriptorCodeName(model);
  head["bbox_min"] = Vec3Json(model.bbox_min);
  head["bbox_max"] = Vec3Json(model.bbox_max);
  head["source"] = model.source;
  head["num_points"] = model.points.size();
  head["num_views"] = model.views.size();
  head["num_cameras"] = model.cameras.size();
  sections.emplace_back("HEAD", head.dump());

  std::string pnts;
  pnts.reserve(model.points.size() * kPointBytes);
  for (const auto& p : model.points)
    for (int k = 0; k < 3; ++k) Put<float>(&pnts, p[k]);
  sections.emplace_back("PNTS", std::move(pnts));

  // Format 3: how many views each point has (they follow in point order).
  std::vector<uint8_t> views_per_point(model.points.size(), 0);
  if (implicit_views)
    for (const ModelView& v : model.views) ++views_per_point[v.point_index];
  std::string stat;
  for (size_t i = 0; i < model.stats.size(); ++i) {
    const PointStats& s = model.stats[i];
    if (compact) {
      Put<uint16_t>(&stat, Saturate<uint16_t>(s.track_length));
      Put<uint16_t>(&stat, Saturate<uint16_t>(1000.0 * s.reproj_error_px));
    } else {
      Put<uint32_t>(&stat, s.track_length);
      Put<float>(&stat, s.reproj_error_px);
    }
    for (uint8_t c : s.rgb) Put<uint8_t>(&stat, c);
    Put<uint8_t>(&stat, views_per_point[i]);
  }
  sections.emplace_back("STAT", std::move(stat));

  if (quantized && model.quantizer.rotated()) {
    const ProductQuantizer& q = model.quantizer;
    std::string rot;
    Put<uint32_t>(&rot, static_cast<uint32_t>(q.dims));
    for (float v : q.mean) Put<float>(&rot, v);
    for (float v : q.basis_scale) Put<float>(&rot, v);
    for (float v : q.coordinate_scale) Put<float>(&rot, v);
    rot.append(reinterpret_cast<const char*>(q.basis.data()), q.basis.size());
    sections.emplace_back("PQRT", std::move(rot));
  }
  if (quantized) {
    std::string book;
    Put<uint32_t>(&book, static_cast<uint32_t>(model.quantizer.subspaces));
    Put<uint32_t>(&book, static_cast<uint32_t>(model.quantizer.centroids));
    book.append(reinterpret_cast<const char*>(model.quantizer.codebook.data()),
                model.quantizer.codebook.size());
    sections.emplace_back("PQCB", std::move(book));
    sections.emplace_back("PQCD",
                          std::string(reinterpret_cast<const char*>(
                                          model.descriptor_codes.data()),
                                      model.descriptor_codes.size()));
  } else {
    sections.emplace_back(
        "DESC",
        std::string(reinterpret_cast<const char*>(model.descriptors.data()),
                    static_cast<size_t>(model.descriptors.size())));
  }

  std::string view;
  for (const ModelView& v : model.views) {
    if (implicit_views) {
      Put<uint16_t>(&view, static_cast<uint16_t>(v.camera_index));
      continue;
    }
    Put<uint32_t>(&view, v.point_index);
    if (compact) {
      for (int16_t q : EncodeDirection(v.direction)) Put<int16_t>(&view, q);
      Put<uint16_t>(&view, static_cast<uint16_t>(v.camera_index));
    } else {
      for (int k = 0; k < 3; ++k) Put<float>(&view, v.direction[k]);
      Put<uint32_t>(&view, v.camera_index);
    }
  }
  sections.emplace_back("VIEW", std::move(view));
  sections.emplace_back("CAMS", CamerasJson(model.cameras).dump());

  std::string out(kMagic, sizeof(kMagic));
  Put<uint32_t>(&out, version);
  Put<uint32_t>(&out, static_cast<uint32_t>(sections.size()));
  const size_t table_end = kFixedHeader + sections.size() * kSectionEntry + 4;
  uint64_t offset = (table_end + 7) / 8 * 8;
  std::string table;
  for (const auto& [tag, data] : sections) {
    table.append(tag);
    Put<uint32_t>(&table, Crc32(data.data(), data.size()));
    Put<uint64_t>(&table, offset);
    Put<uint64_t>(&table, data.size());
    offset = (offset + data.size() + 7) / 8 * 8;
  }
  out += table;
  Put<uint32_t>(&out, Crc32(out.data(), out.size()));
  if (offset > kMaxModelBytes) {
    throw std::runtime_error(
        "model '" + model.name + "' would take " + std::to_string(offset) +
        " bytes, more than the model size limit of " +
        std::to_string(kMaxModelBytes >> 20) +
        " MiB (fewer images or features per image make it smaller)");
  }
  for (const auto& [tag, data] : sections) {
    out.resize((out.size() + 7) / 8 * 8, '\0');
    out += data;
  }
  return out;
}

void WriteModel(const std::string& path, const ObjectModel& model,
                uint32_t version) {
  WriteFileAtomic(path, SerializeModel(model, version));
}

ObjectModel ParseModel(const std::string& bytes, const std::string& name) {
  auto fail = [&](const std::string& what) -> void {
    throw ModelError(name + ": " + what);
  };
  if (!HostIsLittleEndian()) fail("model reader needs a little-endian host");
  if (bytes.size() > kMaxModelBytes) {
    fail("larger than the model size limit of " +
         std::to_string(kMaxModelBytes >> 20) + " MiB");
  }
  if (bytes.size() < kFixedHeader) {
    if (bytes.size() >= 4 && std::memcmp(bytes.data(), kMagic, 4) != 0) {
      fail("not a siftcloud model (wrong magic)");
    }
    fail("truncated: " + std::to_string(bytes.size()) +
         " bytes is less than a header");
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    fail("not a siftcloud model (wrong magic)");
  }
  const uint32_t version = Get<uint32_t>(bytes.data() + 8);
  if (version == 0) fail("invalid format version 0");
  if (version > kModelFormatVersion) {
    fail("format version " + std::to_string(version) +
         " is newer than this program supports (" +
         std::to_string(kModelFormatVersion) + "); update siftcloud");
  }
  const uint32_t num_sections = Get<uint32_t>(bytes.data() + 12);
  if (num_sections > kMaxSections)
    fail("implausible section count " + std::to_string(num_sections));
  const size_t table_end = kFixedHeader + num_sections * kSectionEntry;
  if (bytes.size() < table_end + 4) fail("truncated in the section table");
  if (Crc32(bytes.data(), table_end) !=
      Get<uint32_t>(bytes.data() + table_end)) {
    fail("bad checksum of the header and section table");
  }
  struct Section {
    uint32_t crc;
    uint64_t offset, size;
  };
  std::map<std::string, Section> table;
  for (uint32_t i = 0; i < num_sections; ++i) {
    const char* e = bytes.data() + kFixedHeader + i * kSectionEntry;
    const std::string tag(e, 4);
    Section s{Get<uint32_t>(e + 4), Get<uint64_t>(e + 8),
              Get<uint64_t>(e + 16)};
    if (s.offset > bytes.size() || s.size > bytes.size() - s.offset) {
      fail("truncated: section " + tag + " extends past the end of the file");
    }
    table[tag] = s;
  }
  auto section = [&](const char* tag) -> std::string_view {
    auto it = table.find(tag);
    if (it == table.end()) fail(std::string("missing section ") + tag);
    const Section& s = it->second;
    const std::string_view data(bytes.data() + s.offset, s.size);
    if (Crc32(data.data(), data.size()) != s.crc) {
      fail(std::string("bad checksum in section ") + tag);
    }
    return data;
  };

  ObjectModel model;
  model.format_version = version;
  size_t num_points = 0, num_views = 0, num_cameras = 0;
  std::string descriptor_code;
  try {
    const std::string_view head_bytes = section("HEAD");
    const nlohmann::json head =
        nlohmann::json::parse(head_bytes.begin(), head_bytes.end());
    model.name = head.at("name").get<std::string>();
    model.units = head.at("units").get<std::string>();
    model.scale_source = head.at("scale_source").get<std::string>();
    model.feature_options = FeatureOptionsFromJson(head.at("feature_options"));
    const std::string kind = head.at("descriptor_kind").get<std::string>();
    if (kind == "rootsift_u8") {
      model.descriptor_kind = DescriptorKind::kRootSiftU8;
    } else if (kind == "colmap_sift_u8") {
      model.descriptor_kind = DescriptorKind::kColmapSiftU8;
    } else {
      fail("unknown descriptor kind '" + kind + "'");
    }
    for (int k = 0; k < 3; ++k) {
      model.bbox_min[k] = head.at("bbox_min").at(k).get<float>();
      model.bbox_max[k] = head.at("bbox_max").at(k).get<float>();
    }
    model.source = head.at("source");
    descriptor_code = head.value("descriptor_code", std::string("u8"));
    num_points = head.at("num_points").get<size_t>();
    num_views = head.at("num_views").get<size_t>();
    num_cameras = head.at("num_cameras").get<size_t>();
  } catch (const ModelError&) {
    throw;
  } catch (const std::exception& e) {
    fail(std::string("bad header: ") + e.what());
  }

  if (version < 2 && descriptor_code != "u8")
    fail("descriptor code '" + descriptor_code + "' in a version 1 file");

  // Sizes against counts, before any allocation.
  const std::string_view pnts = section("PNTS");
  const std::string_view stat = section("STAT");
  const std::string_view view = section("VIEW");
  if (num_points > pnts.size() / kPointBytes ||
      pnts.size() != num_points * kPointBytes)
    fail("section PNTS has " + std::to_string(pnts.size()) + " bytes for " +
         std::to_string(num_points) + " points");
  const bool compact = version >= 2;
  const size_t stat_bytes = compact ? kStatBytes2 : kStatBytes;
  const bool implicit_views = version >= 3;
  const size_t view_bytes =
      implicit_views ? kViewBytes3 : (compact ? kViewBytes2 : kViewBytes);
  if (stat.size() != num_points * stat_bytes)
    fail("section STAT size does not match the point count");
  const bool quantized = descriptor_code != "u8";
  std::string_view desc, book, codes, rot;
  if (!quantized) {
    desc = section("DESC");
    if (num_views > desc.size() / 128 || desc.size() != num_views * 128)
      fail("section DESC size does not match the view count");
  } else {
    book = section("PQCB");
    codes = section("PQCD");
    if (book.size() < 8) fail("section PQCB is too short");
    ProductQuantizer& q = model.quantizer;
    q.subspaces = static_cast<int>(
        std::min<uint32_t>(Get<uint32_t>(book.data()), 1u << 20));
    q.centroids = static_cast<int>(
        std::min<uint32_t>(Get<uint32_t>(book.data() + 4), 1u << 20));
    const bool rotated = descriptor_code.rfind("opq", 0) == 0;
    if (descriptor_code !=
        (rotated ? "opq" : "pq") + std::to_string(q.subspaces))
      fail("descriptor code '" + descriptor_code +
           "' does not match the codebook's " + std::to_string(q.subspaces) +
           " subspaces");
    if (rotated) {
      if (version < 4)
        fail("descriptor code '" + descriptor_code + "' in a version " +
             std::to_string(version) + " file");
      rot = section("PQRT");
      if (rot.size() < 4) fail("section PQRT is too short");
      q.dims = static_cast<int>(
          std::min<uint32_t>(Get<uint32_t>(rot.data()), 1u << 20));
      if (q.dims < 1 || q.dims > 128)
        fail("section PQRT has " + std::to_string(q.dims) +
             " rotated coordinates (1..128)");
      if (rot.size() != 4 + 128 * 4 + static_cast<size_t>(q.dims) * (8 + 128))
        fail("section PQRT size does not match its " + std::to_string(q.dims) +
             " coordinates");
      if (q.subspaces < 1 || q.dims % q.subspaces != 0 ||
          q.dims < q.subspaces || q.centroids < 1 || q.centroids > 256)
        fail("section PQCB has an invalid codebook shape");
    } else if (q.subspaces < 1 || 128 % q.subspaces != 0 || q.centroids < 1 ||
               q.centroids > 256) {
      fail("section PQCB has an invalid codebook shape");
    }
    if (book.size() != 8 + static_cast<size_t>(q.centroids) * q.dims)
      fail("section PQCB size does not match its codebook shape");
    const size_t m = static_cast<size_t>(model.quantizer.subspaces);
    // The decoded rows take 128 bytes each: as many as a model of 128-byte
    // rows could hold at most.
    if (num_views > kMaxModelBytes / 128)
      fail("implausible view count " + std::to_string(num_views));
    if (num_views > codes.size() / m || codes.size() != num_views * m)
      fail("section PQCD size does not match the view count");
  }
  if (view.size() != num_views * view_bytes)
    fail("section VIEW size does not match the view count");

  model.points.resize(num_points);
  model.stats.resize(num_points);
  for (size_t i = 0; i < num_points; ++i) {
    for (int k = 0; k < 3; ++k)
      model.points[i][k] = Get<float>(pnts.data() + i * kPointBytes + 4 * k);
    const char* s = stat.data() + i * stat_bytes;
    if (compact) {
      model.stats[i].track_length = Get<uint16_t>(s);
      model.stats[i].reproj_error_px = Get<uint16_t>(s + 2) / 1000.f;
    } else {
      model.stats[i].track_length = Get<uint32_t>(s);
      model.stats[i].reproj_error_px = Get<float>(s + 4);
    }
    const char* rgb = s + (compact ? 4 : 8);
    for (int k = 0; k < 3; ++k)
      model.stats[i].rgb[k] = static_cast<uint8_t>(rgb[k]);
  }
  if (!quantized) {
    model.descriptors.resize(static_cast<Eigen::Index>(num_views), 128);
    if (num_views > 0)
      std::memcpy(model.descriptors.data(), desc.data(), desc.size());
  } else {
    ProductQuantizer& q = model.quantizer;
    q.codebook.assign(book.begin() + 8, book.end());
    if (!rot.empty()) {
      const size_t d = static_cast<size_t>(q.dims);
      const char* r = rot.data() + 4;
      auto floats = [&](std::vector<float>* out, size_t n) {
        out->resize(n);
        for (size_t i = 0; i < n; ++i, r += 4) (*out)[i] = Get<float>(r);
      };
      floats(&q.mean, 128);
      floats(&q.basis_scale, d);
      floats(&q.coordinate_scale, d);
      q.basis.resize(d * 128);
      std::memcpy(q.basis.data(), r, q.basis.size());
      try {
        q.Check();
      } catch (const std::invalid_argument& e) {
        fail(std::string("section PQRT: ") + e.what());
      }
    }
    model.descriptor_codes.assign(codes.begin(), codes.end());
    try {
      model.descriptors = DecodeDescriptors(
          model.quantizer, model.descriptor_codes.data(), num_views);
    } catch (const std::invalid_argument& e) {
      fail(std::string("section PQCD: ") + e.what());
    }
  }
  try {
    const std::string_view cams = section("CAMS");
    const nlohmann::json list = nlohmann::json::parse(cams.begin(), cams.end());
    if (!list.is_array() || list.size() != num_cameras)
      fail("camera table size does not match the header");
    for (const auto& c : list) {
      ModelCamera cam;
      cam.name = c.at("name").get<std::string>();
      const auto q = c.at("q_wxyz").get<std::vector<double>>();
      const auto t = c.at("t").get<std::vector<double>>();
      if (q.size() != 4 || t.size() != 3)
        fail("bad camera pose in the camera table");
      cam.cam_from_object = Rigid3d(Eigen::Quaterniond(q[0], q[1], q[2], q[3]),
                                    Eigen::Vector3d(t[0], t[1], t[2]));
      cam.intrinsics.width = c.at("width").get<int>();
      cam.intrinsics.height = c.at("height").get<int>();
      cam.intrinsics.fx = c.at("fx").get<double>();
      cam.intrinsics.fy = c.at("fy").get<double>();
      cam.intrinsics.cx = c.at("cx").get<double>();
      cam.intrinsics.cy = c.at("cy").get<double>();
      cam.intrinsics.distortion =
          c.at("distortion").get<std::array<double, 5>>();
      cam.intrinsics.Check();
      model.cameras.push_back(cam);
    }
  } catch (const ModelError&) {
    throw;
  } catch (const std::exception& e) {
    fail(std::string("bad camera table: ") + e.what());
  }
  if (implicit_views) {
    // Each point's views follow in order, as many as its STAT record says;
    // the direction is the one to the view's camera.
    size_t first = 0;
    model.views.resize(num_views);
    for (size_t i = 0; i < num_points; ++i) {
      const size_t count =
          static_cast<uint8_t>(stat[i * stat_bytes + kStatBytes2 - 1]);
      if (count > num_views - first)
        fail("section STAT counts more views than the header's " +
             std::to_string(num_views));
      for (size_t j = first; j < first + count; ++j) {
        ModelView& v = model.views[j];
        v.point_index = static_cast<uint32_t>(i);
        v.camera_index = Get<uint16_t>(view.data() + j * view_bytes);
        if (v.camera_index >= model.cameras.size())
          fail("view " + std::to_string(j) + " refers to missing camera " +
               std::to_string(v.camera_index));
        const Eigen::Vector3d d =
            DirectionToCamera(model.cameras[v.camera_index], model.points[i]);
        if (!d.allFinite())
          fail("point " + std::to_string(i) +
               " is not finite or lies at its camera's centre");
        v.direction = d.cast<float>();
      }
      first += count;
    }
    if (first != num_views)
      fail("section STAT counts " + std::to_string(first) +
           " views, the header " + std::to_string(num_views));
  } else {
    model.views.resize(num_views);
    for (size_t i = 0; i < num_views; ++i) {
      const char* v = view.data() + i * view_bytes;
      model.views[i].point_index = Get<uint32_t>(v);
      if (compact) {
        model.views[i].direction =
            DecodeDirection(Get<int16_t>(v + 4), Get<int16_t>(v + 6));
        model.views[i].camera_index = Get<uint16_t>(v + 8);
      } else {
        for (int k = 0; k < 3; ++k)
          model.views[i].direction[k] = Get<float>(v + 4 + 4 * k);
        model.views[i].camera_index = Get<uint32_t>(v + 16);
      }
    }
  }

  try {
    model.Check(/*check_decoding=*/false);  // The decoding is the codes'.
  } catch (const std::invalid_argument& e) {
    fail(std::string("inconsistent model: ") + e.what());
  }
  return model;
}

ObjectModel ReadModel(const std::string& path) {
  if (!FileExists(path))
    throw std::runtime_error(path + ": model file not found");
  std::error_code ec;
  const uint64_t size = std::filesystem::file_size(path, ec);
  if (ec) throw std::runtime_error(path + ": cannot read: " + ec.message());
  if (size > kMaxModelBytes) {
    throw std::runtime_error(path + ": " + std::to_string(size) +
                             " bytes exceed the model size limit of " +
                             std::to_string(kMaxModelBytes >> 20) + " MiB");
  }
  return ParseModel(ReadFileBytes(path), path);
}

}  // namespace scm
