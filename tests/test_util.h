#pragma once

#include <cstdint>
#include <filesystem>
#include <random>
#include <string>

#include <gmock/gmock.h>

#include "common/rigid3.h"

namespace scm::test {

// The seed the test main gives every RNG before each test.
constexpr uint32_t kTestSeed = 20261214;

// The shared test RNG, reseeded before each test by the test main.
std::mt19937& TestRng();

// A fresh, empty folder under the system temp folder, removed when the
// object goes out of scope.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string File(const std::string& name) const {
    return (path_ / name).string();
  }

 private:
  std::filesystem::path path_;
};

// Matches a Rigid3d within a rotation (degrees) and translation (absolute)
// tolerance: EXPECT_THAT(pose, PoseNear(gt, 0.5, 0.005)).
MATCHER_P3(PoseNear, expected, max_rotation_deg, max_translation, "") {
  const double rot = RotationAngleDeg(arg.rotation, expected.rotation);
  const double trans = (arg.translation - expected.translation).norm();
  *result_listener << "rotation error " << rot << " deg, translation error "
                   << trans;
  return rot <= max_rotation_deg && trans <= max_translation;
}

}  // namespace scm::test
