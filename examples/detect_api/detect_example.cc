// Detects the objects of one or more models in an image with the C++ API and
// prints each pose (x_cam = R * X_object + t, model units).
//   detect_example MODEL.scm CAMERA.yaml IMAGE
#include <cstdio>
#include <exception>
#include <vector>

#include "common/camera.h"
#include "common/image_io.h"
#include "common/model.h"
#include "detector/detector.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s MODEL.scm CAMERA.yaml IMAGE\n", argv[0]);
    return 2;
  }
  // Bound OpenCV's decoder as the project's tools do (the library leaves the
  // process environment to the program).
  scm::SetDecoderPixelLimit();
  try {
    std::vector<scm::ObjectModel> models = {scm::ReadModel(argv[1])};
    const scm::Detector detector(std::move(models), scm::DetectorOptions());
    const cv::Mat image = scm::ReadImageGray(argv[3]);
    const scm::CameraIntrinsics camera = scm::CalibrationForImage(
        scm::ReadCalibration(argv[2]), image.cols, image.rows, argv[2]);
    const scm::DetectionReport report = detector.Detect(image, camera);
    if (report.detections.empty()) std::printf("absent\n");
    for (const scm::Detection& d : report.detections) {
      const Eigen::Matrix3d r = d.cam_from_object.RotationMatrix();
      const Eigen::Vector3d& t = d.cam_from_object.translation;
      std::printf(
          "%s: score %.3f, %d inliers, t = [%g %g %g], R row 0 = "
          "[%g %g %g]\n",
          d.model_name.c_str(), d.score, d.num_inliers, t.x(), t.y(), t.z(),
          r(0, 0), r(0, 1), r(0, 2));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "detect_example: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
