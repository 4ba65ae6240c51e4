#include "common/model_picture.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

namespace scm {
namespace {

// A view direction: image x and y axes (object units) and the direction
// towards the viewer (for depth order).
struct View {
  const char* title;
  Eigen::Vector3d right, up, towards;
};

std::vector<View> Views() {
  const double a = 35.0 * M_PI / 180, e = 30.0 * M_PI / 180;
  const Eigen::Vector3d towards(std::cos(e) * std::sin(a),
                                -std::cos(e) * std::cos(a), std::sin(e));
  const Eigen::Vector3d right =
      Eigen::Vector3d::UnitZ().cross(towards).normalized();
  const Eigen::Vector3d up = towards.cross(right).normalized();
  return {{"from above (x right, y up)", Eigen::Vector3d::UnitX(),
           Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ()},
          {"from the front (x right, z up)", Eigen::Vector3d::UnitX(),
           Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitY()},
          {"three-quarter view", right, up, towards}};
}

// The colour of a track length on the scale from 2 to `longest` photos
// (logarithmic: most points are seen a few times).
cv::Scalar TrackColour(double length, double longest) {
  const double span = std::log(std::max(3.0, longest) / 2.0);
  const double f =
      std::clamp(std::log(std::max(2.0, length) / 2.0) / span, 0.0, 1.0);
  cv::Mat one(1, 1, CV_8UC1,
              cv::Scalar(static_cast<int>(std::lround(255 * f))));
  cv::Mat rgb;
  cv::applyColorMap(one, rgb, cv::COLORMAP_VIRIDIS);
  const cv::Vec3b c = rgb.at<cv::Vec3b>(0, 0);
  return cv::Scalar(c[0], c[1], c[2]);
}

void Text(cv::Mat& image, const std::string& text, cv::Point at, double scale,
          const cv::Scalar& colour = cv::Scalar::all(230)) {
  cv::putText(image, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1,
              cv::LINE_AA);
}

// One panel: the points (and cameras) projected on the view's axes.
cv::Mat Panel(const ObjectModel& m, const View& v, int px,
              const std::vector<Eigen::Vector3d>& centres,
              const std::vector<Eigen::Vector3d>& looks, double longest) {
  cv::Mat panel(px, px, CV_8UC3, cv::Scalar(32, 32, 32));
  // The frame: every point and camera centre, with a margin.
  double lo_x = 1e300, hi_x = -1e300, lo_y = 1e300, hi_y = -1e300;
  auto extend = [&](const Eigen::Vector3d& p) {
    const double x = p.dot(v.right), y = p.dot(v.up);
    lo_x = std::min(lo_x, x), hi_x = std::max(hi_x, x);
    lo_y = std::min(lo_y, y), hi_y = std::max(hi_y, y);
  };
  for (const Eigen::Vector3f& p : m.points) extend(p.cast<double>());
  for (const Eigen::Vector3d& c : centres) extend(c);
  const int top = 28;  // The title's band.
  const double span = std::max({hi_x - lo_x, hi_y - lo_y, 1e-9});
  const double scale = (px - top - 16) / span;
  const double mid_x = 0.5 * (lo_x + hi_x), mid_y = 0.5 * (lo_y + hi_y);
  auto to_pixel = [&](const Eigen::Vector3d& p) {
    return cv::Point2d(px / 2.0 + (p.dot(v.right) - mid_x) * scale,
                       top + (px - top) / 2.0 - (p.dot(v.up) - mid_y) * scale);
  };
  // Nearer points over farther ones.
  std::vector<size_t> order(m.points.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return m.points[a].cast<double>().dot(v.towards) <
           m.points[b].cast<double>().dot(v.towards);
  });
  const int radius = std::max(1, px / 240);
  for (const size_t i : order) {
    const double length = i < m.stats.size() ? m.stats[i].track_length : 2;
    cv::circle(panel, to_pixel(m.points[i].cast<double>()), radius,
               TrackColour(length, longest), cv::FILLED, cv::LINE_AA);
  }
  const double look = 0.06 * span;
  for (size_t k = 0; k < centres.size(); ++k) {
    const cv::Point2d c = to_pixel(centres[k]);
    cv::line(panel, c, to_pixel(centres[k] + look * looks[k]),
             cv::Scalar(80, 160, 255), 1, cv::LINE_AA);
    cv::circle(panel, c, radius + 2, cv::Scalar(80, 160, 255), cv::FILLED,
               cv::LINE_AA);
  }
  if (m.points.empty()) Text(panel, "no points", cv::Point(12, px / 2), 0.6);
  Text(panel, v.title, cv::Point(8, 19), 0.5);
  return panel;
}

}  // namespace

cv::Mat DrawModelPicture(const ObjectModel& model, int panel_px) {
  if (panel_px < 120)
    throw std::invalid_argument("model picture: panels of at least 120 px");
  std::vector<Eigen::Vector3d> centres, looks;
  for (const ModelCamera& c : model.cameras) {
    const Eigen::Matrix3d r = c.cam_from_object.RotationMatrix();
    centres.push_back(-r.transpose() * c.cam_from_object.translation);
    looks.push_back(r.transpose() * Eigen::Vector3d::UnitZ());
  }
  double longest = 2;
  for (const PointStats& s : model.stats)
    longest = std::max(longest, static_cast<double>(s.track_length));
  const std::vector<View> views = Views();
  const int legend = 64;
  cv::Mat out(panel_px + legend, panel_px * static_cast<int>(views.size()),
              CV_8UC3, cv::Scalar(20, 20, 20));
  for (size_t k = 0; k < views.size(); ++k) {
    Panel(model, views[k], panel_px, centres, looks, longest)
        .copyTo(out(
            cv::Rect(static_cast<int>(k) * panel_px, 0, panel_px, panel_px)));
  }
  // The legend: what the picture shows and the colour scale.
  char line[256];
  std::snprintf(line, sizeof(line),
                "%s: %zu points, %zu training cameras (orange: centre and "
                "viewing direction); units %s",
                model.name.c_str(), model.points.size(), model.cameras.size(),
                model.units.c_str());
  Text(out, line, cv::Point(10, panel_px + 22), 0.5);
  const int bar_x = 10, bar_y = panel_px + 34, bar_w = 240, bar_h = 14;
  for (int i = 0; i < bar_w; ++i) {
    const double length = 2.0 * std::pow(std::max(3.0, longest) / 2.0,
                                         static_cast<double>(i) / (bar_w - 1));
    cv::line(out, cv::Point(bar_x + i, bar_y),
             cv::Point(bar_x + i, bar_y + bar_h), TrackColour(length, longest));
  }
  std::snprintf(line, sizeof(line),
                "points coloured by the photos that saw them: 2 (left) to "
                "%.0f (right)",
                std::max(3.0, longest));
  Text(out, line, cv::Point(bar_x + bar_w + 12, bar_y + bar_h - 2), 0.45);
  return out;
}

}  // namespace scm
