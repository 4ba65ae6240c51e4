#include "common/ground_truth.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace scm {

const GroundTruthCamera* GroundTruthCameras::Find(
    const std::string& name) const {
  for (const auto& c : cameras) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

GroundTruthCameras ReadCamsTxt(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open camera file");
  GroundTruthCameras out;
  out.units = "unknown";
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    if (line[0] == '#') {
      const size_t at = line.find("world units:");
      if (at != std::string::npos) {
        std::istringstream ss(line.substr(at + 12));
        ss >> out.units;
      }
      continue;
    }
    std::istringstream ss(line);
    GroundTruthCamera c;
    double v[16];
    ss >> c.name;
    for (double& x : v) ss >> x;
    std::string extra;
    if (!ss || (ss >> extra)) {
      throw std::runtime_error(path + ":" + std::to_string(line_no) +
                               ": expected a name and 16 numbers");
    }
    c.fx = v[0];
    c.fy = v[1];
    c.cx = v[2];
    c.cy = v[3];
    Eigen::Matrix3d r;
    r << v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12];
    if ((r * r.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3 ||
        r.determinant() < 0) {
      throw std::runtime_error(path + ":" + std::to_string(line_no) +
                               ": R is not a rotation");
    }
    c.cam_from_world = Rigid3d(r, Eigen::Vector3d(v[13], v[14], v[15]));
    out.cameras.push_back(c);
  }
  if (out.cameras.empty()) throw std::runtime_error(path + ": no cameras");
  return out;
}

}  // namespace scm
