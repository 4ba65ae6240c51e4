#include "common/model_sections.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "common/crc32.h"

namespace scm::model_sections {
namespace {

// PNG-style magic: a non-ASCII first byte and CR LF / ^Z / LF catch text-mode
// transfers and truncation to text.
constexpr char kMagic[8] = {'\x89', 'S', 'C', 'M', '\r', '\n', '\x1a', '\n'};
constexpr size_t kPointBytes = 12;
// Format 1 records; format 2 stores the same fields in fewer bytes.
constexpr size_t kStatBytes1 = 12;
constexpr size_t kViewBytes1 = 20;
constexpr size_t kStatBytes2 = 8;
constexpr size_t kViewBytes2 = 10;
// Format 3: a view record is its camera index alone (the point follows from
// the views' order and the per-point counts in STAT, the direction from the
// camera centre).
constexpr size_t kViewBytes3 = 2;
constexpr uint32_t kMaxCameras = 65535;      // uint16 camera index
constexpr uint32_t kMaxViewsPerPoint = 255;  // uint8 count in STAT
// How far a view's direction may be from the direction to its camera, which
// is all the format stores.
constexpr double kMaxImplicitDirectionDeg = 0.01;

float SignNotZero(float v) { return v < 0 ? -1.f : 1.f; }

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

[[noreturn]] void Fail(const std::string& what) { throw FormatError(what); }

nlohmann::json Vec3Json(const Eigen::Vector3f& v) {
  return {v.x(), v.y(), v.z()};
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

// The format derives the view records' point and direction; refuses a model
// whose views it could not reproduce.
void CheckImplicitViews(const ObjectModel& model) {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument(
        "model: " + what + " (the format stores a view as its camera alone)");
  };
  uint32_t run = 0;
  for (size_t i = 0; i < model.views.size(); ++i) {
    const ModelView& v = model.views[i];
    const bool same = i > 0 && model.views[i - 1].point_index == v.point_index;
    if (i > 0 && !same && model.views[i - 1].point_index > v.point_index)
      fail("views are not grouped by point in point order");
    run = same ? run + 1 : 1;
    if (run > kMaxViewsPerPoint)
      fail("point " + std::to_string(v.point_index) + " has more than " +
           std::to_string(kMaxViewsPerPoint) + " views");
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

}  // namespace

// --- Writing ---------------------------------------------------------------

void CheckWritable(const ObjectModel& model) {
  model.Check();
  if (!HostIsLittleEndian())
    throw std::runtime_error("model writer needs a little-endian host");
  CheckImplicitViews(model);
  if (model.cameras.size() > kMaxCameras)
    throw std::invalid_argument("model: more than " +
                                std::to_string(kMaxCameras) +
                                " training cameras");
}

std::string EncodeHead(const ObjectModel& model) {
  nlohmann::json head;
  head["name"] = model.name;
  head["units"] = model.units;
  head["scale_source"] = model.scale_source;
  head["feature_options"] = FeatureOptionsToJson(model.feature_options);
  head["descriptor_kind"] = DescriptorKindName(model.descriptor_kind);
  if (!model.quantizer.empty())
    head["descriptor_code"] = DescriptorCodeName(model);
  head["bbox_min"] = Vec3Json(model.bbox_min);
  head["bbox_max"] = Vec3Json(model.bbox_max);
  head["source"] = model.source;
  head["num_points"] = model.points.size();
  head["num_views"] = model.views.size();
  head["num_cameras"] = model.cameras.size();
  return head.dump();
}

std::string EncodePoints(const ObjectModel& model) {
  std::string pnts;
  pnts.reserve(model.points.size() * kPointBytes);
  for (const auto& p : model.points)
    for (int k = 0; k < 3; ++k) Put<float>(&pnts, p[k]);
  return pnts;
}

std::string EncodeStats(const ObjectModel& model) {
  // How many views each point has (they follow in point order).
  std::vector<uint8_t> views_per_point(model.points.size(), 0);
  for (const ModelView& v : model.views) ++views_per_point[v.point_index];
  std::string stat;
  for (size_t i = 0; i < model.stats.size(); ++i) {
    const PointStats& s = model.stats[i];
    Put<uint16_t>(&stat, Saturate<uint16_t>(s.track_length));
    Put<uint16_t>(&stat, Saturate<uint16_t>(1000.0 * s.reproj_error_px));
    for (uint8_t c : s.rgb) Put<uint8_t>(&stat, c);
    Put<uint8_t>(&stat, views_per_point[i]);
  }
  return stat;
}

std::string EncodeViews(const ObjectModel& model) {
  std::string view;
  for (const ModelView& v : model.views)
    Put<uint16_t>(&view, static_cast<uint16_t>(v.camera_index));
  return view;
}

std::string EncodeCameras(const ObjectModel& model) {
  nlohmann::json list = nlohmann::json::array();
  for (const ModelCamera& c : model.cameras) {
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
  return list.dump();
}

std::vector<Section> EncodeDescriptorSections(const ObjectModel& model) {
  const ProductQuantizer& q = model.quantizer;
  std::vector<Section> sections;
  if (q.empty()) {
    sections.push_back(
        {"DESC",
         std::string(reinterpret_cast<const char*>(model.descriptors.data()),
                     static_cast<size_t>(model.descriptors.size()))});
    return sections;
  }
  if (q.rotated()) {
    std::string rot;
    Put<uint32_t>(&rot, static_cast<uint32_t>(q.dims));
    for (float v : q.mean) Put<float>(&rot, v);
    for (float v : q.basis_scale) Put<float>(&rot, v);
    for (float v : q.coordinate_scale) Put<float>(&rot, v);
    rot.append(reinterpret_cast<const char*>(q.basis.data()), q.basis.size());
    sections.push_back({"PQRT", std::move(rot)});
  }
  std::string book;
  Put<uint32_t>(&book, static_cast<uint32_t>(q.subspaces));
  Put<uint32_t>(&book, static_cast<uint32_t>(q.centroids));
  book.append(reinterpret_cast<const char*>(q.codebook.data()),
              q.codebook.size());
  sections.push_back({"PQCB", std::move(book)});
  sections.push_back({"PQCD", std::string(reinterpret_cast<const char*>(
                                              model.descriptor_codes.data()),
                                          model.descriptor_codes.size())});
  return sections;
}

std::string AssembleFile(const std::vector<Section>& sections,
                         const std::string& model_name) {
  std::string out(kMagic, sizeof(kMagic));
  Put<uint32_t>(&out, kModelFormatVersion);
  Put<uint32_t>(&out, static_cast<uint32_t>(sections.size()));
  const size_t table_end =
      kFixedHeaderBytes + sections.size() * kSectionEntryBytes + 4;
  uint64_t offset = (table_end + 7) / 8 * 8;
  for (const Section& s : sections) {
    out.append(s.tag);
    Put<uint32_t>(&out, Crc32(s.payload.data(), s.payload.size()));
    Put<uint64_t>(&out, offset);
    Put<uint64_t>(&out, s.payload.size());
    offset = (offset + s.payload.size() + 7) / 8 * 8;
  }
  Put<uint32_t>(&out, Crc32(out.data(), out.size()));
  if (offset > kMaxModelBytes) {
    throw std::runtime_error(
        "model '" + model_name + "' would take " + std::to_string(offset) +
        " bytes, more than the model size limit of " +
        std::to_string(kMaxModelBytes >> 20) +
        " MiB (fewer images or features per image make it smaller)");
  }
  for (const Section& s : sections) {
    out.resize((out.size() + 7) / 8 * 8, '\0');
    out += s.payload;
  }
  return out;
}

// --- Reading ---------------------------------------------------------------

uint32_t ReadFixedHeader(std::string_view bytes) {
  if (!HostIsLittleEndian()) Fail("model reader needs a little-endian host");
  if (bytes.size() > kMaxModelBytes) {
    Fail("larger than the model size limit of " +
         std::to_string(kMaxModelBytes >> 20) + " MiB");
  }
  if (bytes.size() < kFixedHeaderBytes) {
    if (bytes.size() >= 4 && std::memcmp(bytes.data(), kMagic, 4) != 0) {
      Fail("not a siftcloud model (wrong magic)");
    }
    Fail("truncated: " + std::to_string(bytes.size()) +
         " bytes is less than a header");
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    Fail("not a siftcloud model (wrong magic)");
  }
  const uint32_t version = Get<uint32_t>(bytes.data() + 8);
  if (version == 0) Fail("invalid format version 0");
  if (version > kModelFormatVersion) {
    Fail("format version " + std::to_string(version) +
         " is newer than this program supports (" +
         std::to_string(kModelFormatVersion) + "); update siftcloud");
  }
  return version;
}

SectionTable::SectionTable(std::string_view bytes) : bytes_(bytes) {
  const uint32_t num_sections = Get<uint32_t>(bytes.data() + 12);
  if (num_sections > kMaxSections)
    Fail("implausible section count " + std::to_string(num_sections));
  const size_t table_end =
      kFixedHeaderBytes + num_sections * kSectionEntryBytes;
  if (bytes.size() < table_end + 4) Fail("truncated in the section table");
  if (Crc32(bytes.data(), table_end) !=
      Get<uint32_t>(bytes.data() + table_end)) {
    Fail("bad checksum of the header and section table");
  }
  for (uint32_t i = 0; i < num_sections; ++i) {
    const char* e = bytes.data() + kFixedHeaderBytes + i * kSectionEntryBytes;
    const std::string tag(e, 4);
    const Entry s{Get<uint32_t>(e + 4), Get<uint64_t>(e + 8),
                  Get<uint64_t>(e + 16)};
    if (s.offset > bytes.size() || s.size > bytes.size() - s.offset) {
      Fail("truncated: section " + tag + " extends past the end of the file");
    }
    entries_[tag] = s;
  }
}

std::string_view SectionTable::Payload(const std::string& tag) const {
  auto it = entries_.find(tag);
  if (it == entries_.end()) Fail("missing section " + tag);
  const Entry& s = it->second;
  const std::string_view data(bytes_.data() + s.offset, s.size);
  if (Crc32(data.data(), data.size()) != s.crc) {
    Fail("bad checksum in section " + tag);
  }
  return data;
}

RecordLayout LayoutOfVersion(uint32_t version) {
  RecordLayout layout;
  layout.compact = version >= 2;
  layout.implicit_views = version >= 3;
  layout.stat_bytes = layout.compact ? kStatBytes2 : kStatBytes1;
  layout.view_bytes = layout.implicit_views
                          ? kViewBytes3
                          : (layout.compact ? kViewBytes2 : kViewBytes1);
  return layout;
}

HeadCounts ParseHead(std::string_view payload, ObjectModel* model) {
  HeadCounts counts;
  try {
    const nlohmann::json head =
        nlohmann::json::parse(payload.begin(), payload.end());
    model->name = head.at("name").get<std::string>();
    model->units = head.at("units").get<std::string>();
    model->scale_source = head.at("scale_source").get<std::string>();
    model->feature_options = FeatureOptionsFromJson(head.at("feature_options"));
    const std::string kind = head.at("descriptor_kind").get<std::string>();
    if (kind == "rootsift_u8") {
      model->descriptor_kind = DescriptorKind::kRootSiftU8;
    } else if (kind == "colmap_sift_u8") {
      model->descriptor_kind = DescriptorKind::kColmapSiftU8;
    } else {
      Fail("unknown descriptor kind '" + kind + "'");
    }
    for (int k = 0; k < 3; ++k) {
      model->bbox_min[k] = head.at("bbox_min").at(k).get<float>();
      model->bbox_max[k] = head.at("bbox_max").at(k).get<float>();
    }
    model->source = head.at("source");
    counts.descriptor_code = head.value("descriptor_code", std::string("u8"));
    counts.num_points = head.at("num_points").get<size_t>();
    counts.num_views = head.at("num_views").get<size_t>();
    counts.num_cameras = head.at("num_cameras").get<size_t>();
  } catch (const FormatError&) {
    throw;
  } catch (const std::exception& e) {
    Fail(std::string("bad header: ") + e.what());
  }
  return counts;
}

void CheckPointRecordSizes(std::string_view pnts, std::string_view stat,
                           const RecordLayout& layout, size_t num_points) {
  if (num_points > pnts.size() / kPointBytes ||
      pnts.size() != num_points * kPointBytes)
    Fail("section PNTS has " + std::to_string(pnts.size()) + " bytes for " +
         std::to_string(num_points) + " points");
  if (stat.size() != num_points * layout.stat_bytes)
    Fail("section STAT size does not match the point count");
}

void CheckViewRecordSize(std::string_view view, const RecordLayout& layout,
                         size_t num_views) {
  if (view.size() != num_views * layout.view_bytes)
    Fail("section VIEW size does not match the view count");
}

namespace {

// PQRT's coordinate count and size, and the codebook's shape for it.
void ReadRotationShape(std::string_view rot, ProductQuantizer* q) {
  if (rot.size() < 4) Fail("section PQRT is too short");
  q->dims =
      static_cast<int>(std::min<uint32_t>(Get<uint32_t>(rot.data()), 1u << 20));
  if (q->dims < 1 || q->dims > 128)
    Fail("section PQRT has " + std::to_string(q->dims) +
         " rotated coordinates (1..128)");
  if (rot.size() != 4 + 128 * 4 + static_cast<size_t>(q->dims) * (8 + 128))
    Fail("section PQRT size does not match its " + std::to_string(q->dims) +
         " coordinates");
  if (q->subspaces < 1 || q->dims % q->subspaces != 0 ||
      q->dims < q->subspaces || q->centroids < 1 || q->centroids > 256)
    Fail("section PQCB has an invalid codebook shape");
}

}  // namespace

DescriptorPayloads ReadDescriptorShape(const SectionTable& table,
                                       uint32_t version,
                                       const HeadCounts& counts,
                                       ProductQuantizer* quantizer) {
  const std::string& code = counts.descriptor_code;
  const size_t num_views = counts.num_views;
  DescriptorPayloads p;
  if (code == "u8") {
    p.desc = table.Payload("DESC");
    if (num_views > p.desc.size() / 128 || p.desc.size() != num_views * 128)
      Fail("section DESC size does not match the view count");
    return p;
  }
  p.book = table.Payload("PQCB");
  p.codes = table.Payload("PQCD");
  if (p.book.size() < 8) Fail("section PQCB is too short");
  ProductQuantizer& q = *quantizer;
  q.subspaces = static_cast<int>(
      std::min<uint32_t>(Get<uint32_t>(p.book.data()), 1u << 20));
  q.centroids = static_cast<int>(
      std::min<uint32_t>(Get<uint32_t>(p.book.data() + 4), 1u << 20));
  const bool rotated = code.rfind("opq", 0) == 0;
  if (code != (rotated ? "opq" : "pq") + std::to_string(q.subspaces))
    Fail("descriptor code '" + code + "' does not match the codebook's " +
         std::to_string(q.subspaces) + " subspaces");
  if (rotated) {
    if (version < 4)
      Fail("descriptor code '" + code + "' in a version " +
           std::to_string(version) + " file");
    p.rot = table.Payload("PQRT");
    ReadRotationShape(p.rot, &q);
  } else if (q.subspaces < 1 || 128 % q.subspaces != 0 || q.centroids < 1 ||
             q.centroids > 256) {
    Fail("section PQCB has an invalid codebook shape");
  }
  if (p.book.size() != 8 + static_cast<size_t>(q.centroids) * q.dims)
    Fail("section PQCB size does not match its codebook shape");
  const size_t m = static_cast<size_t>(q.subspaces);
  // The decoded rows take 128 bytes each: as many as a model of 128-byte
  // rows could hold at most.
  if (num_views > kMaxModelBytes / 128)
    Fail("implausible view count " + std::to_string(num_views));
  if (num_views > p.codes.size() / m || p.codes.size() != num_views * m)
    Fail("section PQCD size does not match the view count");
  return p;
}

void DecodePointsAndStats(std::string_view pnts, std::string_view stat,
                          const RecordLayout& layout, size_t num_points,
                          ObjectModel* model) {
  model->points.resize(num_points);
  model->stats.resize(num_points);
  for (size_t i = 0; i < num_points; ++i) {
    for (int k = 0; k < 3; ++k)
      model->points[i][k] = Get<float>(pnts.data() + i * kPointBytes + 4 * k);
    const char* s = stat.data() + i * layout.stat_bytes;
    PointStats& out = model->stats[i];
    if (layout.compact) {
      out.track_length = Get<uint16_t>(s);
      out.reproj_error_px = Get<uint16_t>(s + 2) / 1000.f;
    } else {
      out.track_length = Get<uint32_t>(s);
      out.reproj_error_px = Get<float>(s + 4);
    }
    const char* rgb = s + (layout.compact ? 4 : 8);
    for (int k = 0; k < 3; ++k) out.rgb[k] = static_cast<uint8_t>(rgb[k]);
  }
}

namespace {

// PQRT's values after its shape (ReadRotationShape): mean, scales, basis.
void DecodeRotation(std::string_view rot, ProductQuantizer* q) {
  const size_t d = static_cast<size_t>(q->dims);
  const char* r = rot.data() + 4;
  auto floats = [&](std::vector<float>* out, size_t n) {
    out->resize(n);
    for (size_t i = 0; i < n; ++i, r += 4) (*out)[i] = Get<float>(r);
  };
  floats(&q->mean, 128);
  floats(&q->basis_scale, d);
  floats(&q->coordinate_scale, d);
  q->basis.resize(d * 128);
  std::memcpy(q->basis.data(), r, q->basis.size());
  try {
    q->Check();
  } catch (const std::invalid_argument& e) {
    Fail(std::string("section PQRT: ") + e.what());
  }
}

}  // namespace

void DecodeDescriptorPayloads(const DescriptorPayloads& payloads,
                              size_t num_views, ObjectModel* model) {
  if (model->quantizer.empty()) {
    model->descriptors.resize(static_cast<Eigen::Index>(num_views), 128);
    if (num_views > 0)
      std::memcpy(model->descriptors.data(), payloads.desc.data(),
                  payloads.desc.size());
    return;
  }
  ProductQuantizer& q = model->quantizer;
  q.codebook.assign(payloads.book.begin() + 8, payloads.book.end());
  if (!payloads.rot.empty()) DecodeRotation(payloads.rot, &q);
  model->descriptor_codes.assign(payloads.codes.begin(), payloads.codes.end());
  try {
    model->descriptors = DecodeDescriptors(
        model->quantizer, model->descriptor_codes.data(), num_views);
  } catch (const std::invalid_argument& e) {
    Fail(std::string("section PQCD: ") + e.what());
  }
}

std::vector<ModelCamera> DecodeCameras(std::string_view cams,
                                       size_t num_cameras) {
  std::vector<ModelCamera> cameras;
  try {
    const nlohmann::json list = nlohmann::json::parse(cams.begin(), cams.end());
    if (!list.is_array() || list.size() != num_cameras)
      Fail("camera table size does not match the header");
    for (const auto& c : list) {
      ModelCamera cam;
      cam.name = c.at("name").get<std::string>();
      const auto q = c.at("q_wxyz").get<std::vector<double>>();
      const auto t = c.at("t").get<std::vector<double>>();
      if (q.size() != 4 || t.size() != 3)
        Fail("bad camera pose in the camera table");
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
      cameras.push_back(cam);
    }
  } catch (const FormatError&) {
    throw;
  } catch (const std::exception& e) {
    Fail(std::string("bad camera table: ") + e.what());
  }
  return cameras;
}

std::vector<ModelView> DecodeImplicitViews(
    std::string_view view, std::string_view stat, const RecordLayout& layout,
    size_t num_views, const std::vector<Eigen::Vector3f>& points,
    const std::vector<ModelCamera>& cameras) {
  std::vector<ModelView> views(num_views);
  size_t first = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const size_t count =
        static_cast<uint8_t>(stat[i * layout.stat_bytes + kStatBytes2 - 1]);
    if (count > num_views - first)
      Fail("section STAT counts more views than the header's " +
           std::to_string(num_views));
    for (size_t j = first; j < first + count; ++j) {
      ModelView& v = views[j];
      v.point_index = static_cast<uint32_t>(i);
      v.camera_index = Get<uint16_t>(view.data() + j * layout.view_bytes);
      if (v.camera_index >= cameras.size())
        Fail("view " + std::to_string(j) + " refers to missing camera " +
             std::to_string(v.camera_index));
      const Eigen::Vector3d d =
          DirectionToCamera(cameras[v.camera_index], points[i]);
      if (!d.allFinite())
        Fail("point " + std::to_string(i) +
             " is not finite or lies at its camera's centre");
      v.direction = d.cast<float>();
    }
    first += count;
  }
  if (first != num_views)
    Fail("section STAT counts " + std::to_string(first) +
         " views, the header " + std::to_string(num_views));
  return views;
}

std::vector<ModelView> DecodeExplicitViews(std::string_view view,
                                           const RecordLayout& layout,
                                           size_t num_views) {
  std::vector<ModelView> views(num_views);
  for (size_t i = 0; i < num_views; ++i) {
    const char* v = view.data() + i * layout.view_bytes;
    views[i].point_index = Get<uint32_t>(v);
    if (layout.compact) {
      views[i].direction =
          DecodeOctahedral(Get<int16_t>(v + 4), Get<int16_t>(v + 6));
      views[i].camera_index = Get<uint16_t>(v + 8);
    } else {
      for (int k = 0; k < 3; ++k)
        views[i].direction[k] = Get<float>(v + 4 + 4 * k);
      views[i].camera_index = Get<uint32_t>(v + 16);
    }
  }
  return views;
}

// Octahedral encoding of a unit vector (Meyer et al. 2010): the sphere is
// mapped to the octahedron |x| + |y| + |z| = 1, whose lower half is folded
// over the upper, and the result flattened onto [-1, 1]^2.
Eigen::Vector3f DecodeOctahedral(int16_t qu, int16_t qv) {
  float u = std::max(qu / 32767.f, -1.f), v = std::max(qv / 32767.f, -1.f);
  const float z = 1 - std::abs(u) - std::abs(v);
  if (z < 0) {
    const float fu = (1 - std::abs(v)) * SignNotZero(u);
    v = (1 - std::abs(u)) * SignNotZero(v);
    u = fu;
  }
  return Eigen::Vector3f(u, v, z).normalized();
}

}  // namespace scm::model_sections
