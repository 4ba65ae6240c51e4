#include "builder/colmap_model.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>

#include "builder/colmap_database.h"
#include "common/file_util.h"

namespace scm {
namespace {

// Little-endian reader over a byte buffer with bounds checks.
class ByteReader {
 public:
  ByteReader(const std::string& data, std::string name)
      : data_(data), name_(std::move(name)) {}

  template <typename T>
  T Read() {
    Need(sizeof(T));
    T v;
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string ReadCString() {
    const size_t end = data_.find('\0', pos_);
    if (end == std::string::npos) Fail("unterminated string");
    std::string s = data_.substr(pos_, end - pos_);
    pos_ = end + 1;
    return s;
  }
  // A count of items of at least `min_item_bytes` each: must fit in what is
  // left, so a corrupt count cannot trigger a huge allocation.
  uint64_t ReadCount(size_t min_item_bytes) {
    const uint64_t n = Read<uint64_t>();
    if (min_item_bytes > 0 && n > Remaining() / min_item_bytes) {
      Fail("count " + std::to_string(n) + " exceeds the file size");
    }
    return n;
  }
  size_t Remaining() const { return data_.size() - pos_; }
  [[noreturn]] void Fail(const std::string& what) const {
    throw std::runtime_error(name_ + ": corrupt COLMAP model file at byte " +
                             std::to_string(pos_) + ": " + what);
  }

 private:
  void Need(size_t n) const {
    if (Remaining() < n) Fail("truncated");
  }
  const std::string& data_;
  std::string name_;
  size_t pos_ = 0;
};

}  // namespace

double SfmModel::MeanTrackLength() const {
  if (points.empty()) return 0;
  double sum = 0;
  for (const auto& [id, p] : points) sum += p.track.size();
  return sum / points.size();
}

double SfmModel::MeanReprojectionError() const {
  if (points.empty()) return 0;
  double sum = 0;
  for (const auto& [id, p] : points) sum += p.error;
  return sum / points.size();
}

std::vector<SfmCamera> ParseColmapCamerasText(const std::string& contents,
                                              const std::string& path) {
  static const std::map<std::string, int> kModels = {
      {"SIMPLE_PINHOLE", 0}, {"PINHOLE", 1}, {"SIMPLE_RADIAL", 2},
      {"RADIAL", 3},         {"OPENCV", 4},  {"FULL_OPENCV", 6}};
  std::vector<SfmCamera> out;
  std::istringstream in(contents);
  int number = 0;
  for (std::string line; std::getline(in, line);) {
    ++number;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    const std::string where = path + ":" + std::to_string(number) + ": ";
    std::istringstream fields(line);
    SfmCamera c;
    std::string model;
    if (!(fields >> c.camera_id >> model >> c.width >> c.height) ||
        c.width <= 0 || c.height <= 0)
      throw std::runtime_error(where +
                               "expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS");
    const auto it = kModels.find(model);
    if (it == kModels.end())
      throw std::runtime_error(where + "camera model '" + model +
                               "' is not one of SIMPLE_PINHOLE, PINHOLE, "
                               "SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV");
    c.model = it->second;
    for (double v; fields >> v;) {
      if (!std::isfinite(v))
        throw std::runtime_error(where + "a parameter is not finite");
      c.params.push_back(v);
    }
    if (!fields.eof())
      throw std::runtime_error(where + "a parameter is not a number");
    const int expected = ColmapCameraModelNumParams(c.model);
    if (static_cast<int>(c.params.size()) != expected)
      throw std::runtime_error(where + model + " has " +
                               std::to_string(expected) + " parameters, got " +
                               std::to_string(c.params.size()));
    out.push_back(c);
  }
  if (out.empty()) throw std::runtime_error(path + ": no cameras");
  return out;
}

CameraIntrinsics ToIntrinsics(const SfmCamera& camera) {
  CameraIntrinsics c;
  c.width = camera.width;
  c.height = camera.height;
  const std::vector<double>& p = camera.params;
  auto unsupported = [&]() {
    return std::runtime_error(
        "COLMAP camera model " + std::to_string(camera.model) +
        " cannot be expressed with OpenCV's 5-coefficient model");
  };
  switch (camera.model) {
    case 0:  // SIMPLE_PINHOLE f cx cy
      c.fx = c.fy = p[0];
      c.cx = p[1];
      c.cy = p[2];
      break;
    case 1:  // PINHOLE fx fy cx cy
      c.fx = p[0];
      c.fy = p[1];
      c.cx = p[2];
      c.cy = p[3];
      break;
    case 2:  // SIMPLE_RADIAL f cx cy k
    case 3:  // RADIAL f cx cy k1 k2
      c.fx = c.fy = p[0];
      c.cx = p[1];
      c.cy = p[2];
      c.distortion[0] = p[3];
      if (camera.model == 3) c.distortion[1] = p[4];
      break;
    case 4:  // OPENCV fx fy cx cy k1 k2 p1 p2
    case 6:  // FULL_OPENCV fx fy cx cy k1 k2 p1 p2 k3 k4 k5 k6
      c.fx = p[0];
      c.fy = p[1];
      c.cx = p[2];
      c.cy = p[3];
      for (int k = 0; k < 4; ++k) c.distortion[k] = p[4 + k];
      if (camera.model == 6) {
        c.distortion[4] = p[8];
        if (p[9] != 0 || p[10] != 0 || p[11] != 0) throw unsupported();
      }
      break;
    default:
      throw unsupported();
  }
  c.cx -= 0.5;  // COLMAP's pixel centres are at +0.5.
  c.cy -= 0.5;
  return c;
}

SfmModel ParseColmapBinaryModel(const std::string& cameras_bin,
                                const std::string& images_bin,
                                const std::string& points_bin,
                                const std::string& folder_name) {
  SfmModel model;
  {
    ByteReader r(cameras_bin, folder_name + "/cameras.bin");
    const uint64_t n = r.ReadCount(24);
    for (uint64_t i = 0; i < n; ++i) {
      SfmCamera c;
      c.camera_id = r.Read<uint32_t>();
      c.model = r.Read<int32_t>();
      const uint64_t w = r.Read<uint64_t>(), h = r.Read<uint64_t>();
      if (w == 0 || h == 0 || w > 100000 || h > 100000)
        r.Fail("bad image size");
      c.width = static_cast<int>(w);
      c.height = static_cast<int>(h);
      const int np = ColmapCameraModelNumParams(c.model);
      if (np < 0) r.Fail("unsupported camera model " + std::to_string(c.model));
      for (int k = 0; k < np; ++k) c.params.push_back(r.Read<double>());
      model.cameras[c.camera_id] = c;
    }
  }
  {
    ByteReader r(images_bin, folder_name + "/images.bin");
    const uint64_t n = r.ReadCount(64);
    for (uint64_t i = 0; i < n; ++i) {
      SfmImage im;
      im.image_id = r.Read<uint32_t>();
      double q[4], t[3];
      for (double& v : q) v = r.Read<double>();
      for (double& v : t) v = r.Read<double>();
      const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
      if (!(std::abs(quat.norm() - 1.0) < 1e-3))
        r.Fail("rotation is not a unit quaternion");
      im.cam_from_world = Rigid3d(quat, Eigen::Vector3d(t[0], t[1], t[2]));
      im.camera_id = r.Read<uint32_t>();
      if (!model.cameras.count(im.camera_id))
        r.Fail("image refers to an unknown camera");
      im.name = r.ReadCString();
      const uint64_t np = r.ReadCount(24);
      im.points2D.reserve(np);
      im.point3D_ids.reserve(np);
      for (uint64_t k = 0; k < np; ++k) {
        const double x = r.Read<double>(), y = r.Read<double>();
        const uint64_t id = r.Read<uint64_t>();
        im.points2D.emplace_back(x - 0.5, y - 0.5);
        im.point3D_ids.push_back(id == UINT64_MAX ? -1
                                                  : static_cast<int64_t>(id));
      }
      model.images[im.image_id] = std::move(im);
    }
  }
  {
    ByteReader r(points_bin, folder_name + "/points3D.bin");
    const uint64_t n = r.ReadCount(43);
    for (uint64_t i = 0; i < n; ++i) {
      SfmPoint p;
      p.point3D_id = static_cast<int64_t>(r.Read<uint64_t>());
      for (int k = 0; k < 3; ++k) p.xyz[k] = r.Read<double>();
      for (int k = 0; k < 3; ++k) p.rgb[k] = r.Read<uint8_t>();
      p.error = r.Read<double>();
      const uint64_t len = r.ReadCount(8);
      p.track.reserve(len);
      for (uint64_t k = 0; k < len; ++k) {
        SfmTrackElement e;
        e.image_id = r.Read<uint32_t>();
        e.point2D_idx = r.Read<uint32_t>();
        auto it = model.images.find(e.image_id);
        if (it == model.images.end() ||
            e.point2D_idx >= it->second.points2D.size()) {
          r.Fail("track refers to an unknown image or 2D point");
        }
        p.track.push_back(e);
      }
      model.points[p.point3D_id] = std::move(p);
    }
  }
  return model;
}

SfmModel ReadColmapBinaryModel(const std::string& folder) {
  namespace fs = std::filesystem;
  for (const char* f : {"cameras.bin", "images.bin", "points3D.bin"}) {
    if (!FileExists((fs::path(folder) / f).string())) {
      throw std::runtime_error(folder +
                               ": not a COLMAP binary model (missing " +
                               std::string(f) + ")");
    }
  }
  return ParseColmapBinaryModel(
      ReadFileBytes((fs::path(folder) / "cameras.bin").string()),
      ReadFileBytes((fs::path(folder) / "images.bin").string()),
      ReadFileBytes((fs::path(folder) / "points3D.bin").string()), folder);
}

}  // namespace scm
