#include "common/surface_cloud.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <stdexcept>

namespace scm {

void SurfaceCloud::Check() const {
  if (points.size() != normals.size())
    throw std::invalid_argument(
        "surface cloud: " + std::to_string(points.size()) + " points, " +
        std::to_string(normals.size()) + " normals");
  if (points.size() > kMaxSurfacePoints)
    throw std::invalid_argument("surface cloud: too many points");
  if (points.empty()) return;
  if (!(spacing > 0) || !std::isfinite(spacing))
    throw std::invalid_argument("surface cloud: spacing must be positive");
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite() || !normals[i].allFinite() ||
        std::abs(normals[i].norm() - 1) > 1e-3f)
      throw std::invalid_argument("surface cloud: point " + std::to_string(i) +
                                  " or its normal is not finite or not unit");
  }
}

namespace {

constexpr size_t kHeaderBytes = 4 + 4 + 6 * 4;  // count, spacing, box.
constexpr size_t kRecordBytes = 9;

template <typename T>
void Put(std::string* out, T value) {
  char b[sizeof(T)];
  std::memcpy(b, &value, sizeof(T));
  out->append(b, sizeof(T));
}

template <typename T>
T Get(const char* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  return value;
}

}  // namespace

std::string EncodeSurfaceCloud(const SurfaceCloud& cloud) {
  cloud.Check();
  Eigen::Vector3f lo = Eigen::Vector3f::Zero(), hi = Eigen::Vector3f::Zero();
  if (!cloud.empty()) {
    lo = hi = cloud.points[0];
    for (const Eigen::Vector3f& p : cloud.points) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  }
  const Eigen::Vector3f step =
      ((hi - lo) / 65534.0f).cwiseMax(Eigen::Vector3f::Constant(1e-9f));
  std::string out;
  out.reserve(kHeaderBytes + kRecordBytes * cloud.points.size());
  Put<uint32_t>(&out, static_cast<uint32_t>(cloud.points.size()));
  Put<float>(&out, cloud.spacing);
  for (int i = 0; i < 3; ++i) Put<float>(&out, lo[i]);
  for (int i = 0; i < 3; ++i) Put<float>(&out, step[i]);
  for (size_t k = 0; k < cloud.points.size(); ++k) {
    for (int i = 0; i < 3; ++i) {
      const long q = std::lround((cloud.points[k][i] - lo[i]) / step[i]);
      Put<int16_t>(&out,
                   static_cast<int16_t>(std::clamp(q, 0L, 65534L) - 32767));
    }
    for (int i = 0; i < 3; ++i)
      Put<int8_t>(&out, static_cast<int8_t>(std::lround(
                            std::clamp(cloud.normals[k][i], -1.f, 1.f) * 127)));
  }
  return out;
}

SurfaceCloud DecodeSurfaceCloud(std::string_view payload) {
  auto fail = [](const std::string& what) {
    throw std::runtime_error("section SURF: " + what);
  };
  if (payload.size() < kHeaderBytes) fail("shorter than its header");
  const char* p = payload.data();
  const uint32_t count = Get<uint32_t>(p);
  if (count > kMaxSurfacePoints) fail("implausible point count");
  if (payload.size() != kHeaderBytes + kRecordBytes * count)
    fail("size " + std::to_string(payload.size()) + " does not fit " +
         std::to_string(count) + " points");
  SurfaceCloud cloud;
  cloud.spacing = Get<float>(p + 4);
  Eigen::Vector3f lo, step;
  for (int i = 0; i < 3; ++i) {
    lo[i] = Get<float>(p + 8 + 4 * i);
    step[i] = Get<float>(p + 20 + 4 * i);
  }
  if (count > 0 &&
      (!(cloud.spacing > 0) || !std::isfinite(cloud.spacing) ||
       !lo.allFinite() || !step.allFinite() || !(step.minCoeff() > 0)))
    fail("bad spacing or quantization box");
  cloud.points.reserve(count);
  cloud.normals.reserve(count);
  for (uint32_t k = 0; k < count; ++k) {
    const char* r = p + kHeaderBytes + kRecordBytes * k;
    Eigen::Vector3f x, n;
    for (int i = 0; i < 3; ++i) {
      x[i] = lo[i] + step[i] * (Get<int16_t>(r + 2 * i) + 32767.0f);
      n[i] = Get<int8_t>(r + 6 + i) / 127.0f;
    }
    if (!x.allFinite()) fail("point " + std::to_string(k) + " not finite");
    if (!(n.norm() > 0.5f))
      fail("point " + std::to_string(k) + " has no normal");
    cloud.points.push_back(x);
    cloud.normals.push_back(n.normalized());
  }
  return cloud;
}

}  // namespace scm
