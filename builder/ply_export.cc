#include "builder/ply_export.h"

#include <sstream>
#include <string>
#include <vector>

#include "common/file_util.h"

namespace scm {

void WritePly(const std::string& path, const ObjectModel& model) {
  std::vector<Eigen::Vector3f> normal(model.points.size(),
                                      Eigen::Vector3f::Zero());
  std::vector<bool> has(model.points.size(), false);
  for (const ModelView& v : model.views) {
    if (!has[v.point_index]) {
      normal[v.point_index] = v.direction;
      has[v.point_index] = true;
    }
  }
  // The name and units go into a one-line comment: a control character
  // (a newline in a name) would break the header.
  const auto one_line = [](std::string text) {
    for (char& c : text)
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) c = ' ';
    return text;
  };
  std::ostringstream out;
  out << "ply\nformat ascii 1.0\ncomment siftcloud model '"
      << one_line(model.name) << "', units " << one_line(model.units)
      << "; normals are view vectors\n"
      << "element vertex " << model.points.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "property float nx\nproperty float ny\nproperty float "
         "nz\nend_header\n";
  for (size_t i = 0; i < model.points.size(); ++i) {
    const Eigen::Vector3f& p = model.points[i];
    const auto& c = model.stats[i].rgb;
    out << p.x() << " " << p.y() << " " << p.z() << " " << int(c[0]) << " "
        << int(c[1]) << " " << int(c[2]) << " " << normal[i].x() << " "
        << normal[i].y() << " " << normal[i].z() << "\n";
  }
  WriteFileAtomic(path, out.str());
}

}  // namespace scm
