#include "detector/sinks.h"

#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/file_util.h"
#include "common/image_io.h"

namespace scm {

BopCsvSink::BopCsvSink(const std::string& path) : path_(path), out_(path) {
  if (!out_) throw std::runtime_error(path + ": cannot open for writing");
  out_ << "scene_id,im_id,obj_id,score,R,t,time\n";
}

void BopCsvSink::Write(int scene_id, int image_id,
                       const std::vector<Detection>& detections,
                       double seconds) {
  for (const Detection& d : detections) {
    const Eigen::Matrix3d r = d.cam_from_object.RotationMatrix();
    const Eigen::Vector3d& t = d.cam_from_object.translation;
    char buf[512];
    std::snprintf(buf, sizeof(buf),
                  "%d,%d,%d,%.6f,%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f "
                  "%.9f,%.6f %.6f %.6f,%.6f\n",
                  scene_id, image_id, d.model_index + 1, d.score, r(0, 0),
                  r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1),
                  r(2, 2), t.x(), t.y(), t.z(), seconds);
    out_ << buf;
  }
  out_.flush();
  if (!out_) {
    throw std::runtime_error(path_ +
                             ": write failed (disk full or output closed)");
  }
}

cv::Mat DrawDetections(const cv::Mat& image, const CameraIntrinsics& camera,
                       const std::vector<Detection>& detections,
                       const std::vector<ObjectModel>& models) {
  cv::Mat out = ToBgr8(image).clone();
  auto project = [&](const Rigid3d& pose, const Eigen::Vector3d& p,
                     cv::Point2f* px) {
    const Eigen::Vector3d c = pose * p;
    if (c.z() <= 1e-6) return false;
    const Eigen::Vector2d q = camera.Project(c);
    *px = cv::Point2f(static_cast<float>(q.x()), static_cast<float>(q.y()));
    return true;
  };
  for (const Detection& d : detections) {
    const ObjectModel& m = models.at(d.model_index);
    const Eigen::Vector3d lo = m.bbox_min.cast<double>(),
                          hi = m.bbox_max.cast<double>();
    std::vector<cv::Point2f> corners(8);
    bool ok = true;
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d p(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                              i & 4 ? hi.z() : lo.z());
      ok = project(d.cam_from_object, p, &corners[i]) && ok;
    }
    if (ok) {
      static const int kEdges[12][2] = {{0, 1}, {1, 3}, {3, 2}, {2, 0},
                                        {4, 5}, {5, 7}, {7, 6}, {6, 4},
                                        {0, 4}, {1, 5}, {2, 6}, {3, 7}};
      for (const auto& e : kEdges) {
        cv::line(out, corners[e[0]], corners[e[1]], cv::Scalar(0, 255, 255), 2,
                 cv::LINE_AA);
      }
    }
    const double axis = 0.4 * (hi - lo).maxCoeff();
    cv::Point2f o, x, y, z;
    if (project(d.cam_from_object, {0, 0, 0}, &o) &&
        project(d.cam_from_object, {axis, 0, 0}, &x) &&
        project(d.cam_from_object, {0, axis, 0}, &y) &&
        project(d.cam_from_object, {0, 0, axis}, &z)) {
      cv::arrowedLine(out, o, x, cv::Scalar(0, 0, 255), 2, cv::LINE_AA);
      cv::arrowedLine(out, o, y, cv::Scalar(0, 255, 0), 2, cv::LINE_AA);
      cv::arrowedLine(out, o, z, cv::Scalar(255, 0, 0), 2, cv::LINE_AA);
    }
    char label[128];
    std::snprintf(label, sizeof(label), "%s %d inliers, score %.2f",
                  d.model_name.c_str(), d.num_inliers, d.score);
    const cv::Point2f at = ok ? corners[0] : cv::Point2f(10, 20);
    cv::putText(out, label, at + cv::Point2f(0, -6), cv::FONT_HERSHEY_SIMPLEX,
                0.5, cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
  }
  return out;
}

OverlaySink::OverlaySink(const std::string& path,
                         const std::vector<ObjectModel>* models)
    : path_(path), models_(models) {
  const std::string ext = std::filesystem::path(path).extension().string();
  video_ = ext == ".mp4" || ext == ".avi";
  if (!video_) {
    std::error_code ec;
    std::filesystem::create_directories(path, ec);
    if (ec)
      throw std::runtime_error(
          path + ": cannot create overlay folder: " + ec.message());
  }
}

void OverlaySink::Write(const std::string& frame_name, const cv::Mat& image,
                        const CameraIntrinsics& camera,
                        const std::vector<Detection>& detections) {
  const cv::Mat drawn = DrawDetections(image, camera, detections, *models_);
  if (video_) {
    if (!writer_.isOpened()) {
      const int fourcc =
          path_.size() > 4 && path_.substr(path_.size() - 4) == ".avi"
              ? cv::VideoWriter::fourcc('M', 'J', 'P', 'G')
              : cv::VideoWriter::fourcc('m', 'p', '4', 'v');
      if (!writer_.open(path_, fourcc, 15, drawn.size())) {
        throw std::runtime_error(path_ +
                                 ": cannot open the overlay video for writing");
      }
    }
    cv::Mat frame = drawn;
    if (frame.size() !=
            cv::Size(
                static_cast<int>(writer_.get(cv::CAP_PROP_FRAME_WIDTH)),
                static_cast<int>(writer_.get(cv::CAP_PROP_FRAME_HEIGHT))) &&
        writer_.get(cv::CAP_PROP_FRAME_WIDTH) > 0) {
      cv::resize(
          drawn, frame,
          cv::Size(static_cast<int>(writer_.get(cv::CAP_PROP_FRAME_WIDTH)),
                   static_cast<int>(writer_.get(cv::CAP_PROP_FRAME_HEIGHT))));
    }
    writer_.write(frame);
    return;
  }
  std::string name = std::filesystem::path(frame_name).stem().string();
  if (name.empty()) name = frame_name;
  std::vector<uchar> png;
  cv::imencode(".png", drawn, png);
  WriteFileAtomic(
      (std::filesystem::path(path_) / (name + ".png")).string(),
      std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

}  // namespace scm
