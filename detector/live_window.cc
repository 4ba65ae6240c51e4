#include "detector/live_window.h"

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>
#include <string_view>

#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/file_util.h"
#include "detector/sinks.h"

namespace scm {
namespace {

constexpr char kWindow[] = "scm-detect";

// A free name for a saved frame: never one that exists (an input, say).
std::string FreeName(const std::string& dir, const std::string& stem) {
  namespace fs = std::filesystem;
  for (int k = 1;; ++k) {
    const std::string name =
        stem + "_shown" + (k == 1 ? "" : "_" + std::to_string(k)) + ".png";
    const fs::path path = fs::path(dir) / name;
    std::error_code ec;
    if (!fs::exists(fs::symlink_status(path, ec))) return path.string();
  }
}

}  // namespace

LiveWindow::LiveWindow(const std::vector<ObjectModel>* models, int wait_ms,
                       std::string save_dir)
    : models_(models), wait_ms_(wait_ms), save_dir_(std::move(save_dir)) {
  if (wait_ms < 0) throw std::invalid_argument("--show-wait must be >= 0");
  const char* x = std::getenv("DISPLAY");
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  if ((!x || !*x) && (!wayland || !*wayland)) {
    throw std::runtime_error(
        "--show needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is "
        "set (on a machine without one: xvfb-run scm-detect ...)");
  }
  try {
    cv::namedWindow(kWindow, cv::WINDOW_AUTOSIZE | cv::WINDOW_GUI_NORMAL);
  } catch (const cv::Exception& e) {
    throw std::runtime_error("--show: cannot open a window: " +
                             std::string(e.what()));
  }
  for (const ObjectModel& m : *models_) extents_.push_back(RobustExtent(m));
}

LiveWindow::~LiveWindow() {
  try {
    cv::destroyWindow(kWindow);
    cv::waitKey(1);  // Lets the toolkit close it.
  } catch (const cv::Exception&) {
    // Nothing to do while closing.
  }
}

cv::Mat LiveWindow::Compose(const std::string& frame_name, const cv::Mat& image,
                            const CameraIntrinsics& camera,
                            const std::vector<Detection>& detections,
                            double detector_ms) const {
  cv::Mat shown = DrawDetections(image, camera, detections, extents_);
  char status[256];
  std::snprintf(status, sizeof(status),
                "%s  detector %.1f ms  shown %.1f fps%s",
                std::filesystem::path(frame_name).filename().string().c_str(),
                detector_ms, shown_fps_, paused_ ? "  PAUSED" : "");
  // A status bar under the picture, apart from the overlay's own label.
  const int bar = std::max(20, shown.rows / 24);
  cv::Mat framed(shown.rows + bar, shown.cols, shown.type(),
                 cv::Scalar::all(0));
  shown.copyTo(framed.rowRange(0, shown.rows));
  const double scale = bar / 36.0;
  cv::putText(framed, status, cv::Point(6, shown.rows + bar * 3 / 4),
              cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255, 255, 255),
              std::max(1, bar / 18), cv::LINE_AA);
  return framed;
}

bool LiveWindow::OnKey(int key, const std::string& frame_name,
                       const cv::Mat& shown) {
  if (key < 0) return true;
  key &= 0xff;
  if (key == 'q' || key == 27) return false;
  if (key == ' ') paused_ = !paused_;
  if (key == 'n' || key == 83) step_ = true;  // 83: the right arrow (GTK).
  if (key == 's') {
    std::string stem = std::filesystem::path(frame_name).stem().string();
    if (stem.empty()) stem = "frame";
    const std::string path = FreeName(save_dir_, stem);
    std::vector<uchar> png;
    cv::imencode(".png", shown, png);
    WriteFileAtomic(path,
                    std::string_view(reinterpret_cast<const char*>(png.data()),
                                     png.size()));
    saved_.push_back(path);
  }
  return true;
}

bool LiveWindow::Show(const std::string& frame_name, const cv::Mat& image,
                      const CameraIntrinsics& camera,
                      const std::vector<Detection>& detections,
                      double detector_ms) {
  const auto now = std::chrono::steady_clock::now();
  if (last_shown_) {
    const double s = std::chrono::duration<double>(now - *last_shown_).count();
    if (s > 0) shown_fps_ = shown_fps_ > 0 ? 0.9 * shown_fps_ + 0.1 / s : 1 / s;
  }
  last_shown_ = now;
  cv::Mat shown = Compose(frame_name, image, camera, detections, detector_ms);
  cv::imshow(kWindow, shown);
  if (!OnKey(cv::waitKey(std::max(1, wait_ms_)), frame_name, shown))
    return false;
  // Paused: the frame stays (redrawn with the state) until space, a step
  // or quit.
  bool was_paused = false;
  while (paused_ && !step_) {
    if (!was_paused) {
      shown = Compose(frame_name, image, camera, detections, detector_ms);
      cv::imshow(kWindow, shown);
      was_paused = true;
    }
    if (!OnKey(cv::waitKey(50), frame_name, shown)) return false;
    if (cv::getWindowProperty(kWindow, cv::WND_PROP_VISIBLE) < 1) return false;
  }
  step_ = false;
  // A closed window is a quit.
  return cv::getWindowProperty(kWindow, cv::WND_PROP_VISIBLE) >= 1;
}

}  // namespace scm
