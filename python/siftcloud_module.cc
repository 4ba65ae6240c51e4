// The Python module (pybind11): the C++ library's models, catalogs,
// detector, tracker and builder, with numpy arrays for images and poses.
// No logic of its own: every call is the library's, and its exceptions
// reach Python with their messages (std::invalid_argument as ValueError,
// std::runtime_error as RuntimeError). Detection, tracking and building
// release the GIL.
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <opencv2/core.hpp>

#include "builder/build.h"
#include "common/camera.h"
#include "common/catalog.h"
#include "common/model.h"
#include "detector/detector.h"
#include "detector/flow_tracker.h"

namespace py = pybind11;

namespace scm {
namespace {

// A numpy image as a cv::Mat over the same memory (no copy): uint8 or
// uint16, H x W or H x W x C with C in {1, 3, 4} (BGR / BGRA, as cv2 gives
// them), rows at any stride (a crop) but pixels and channels packed. Keep
// `array` alive while the Mat is used.
cv::Mat MatOfArray(const py::array& array) {
  const py::buffer_info info = array.request();
  int depth = -1;
  if (info.format == py::format_descriptor<uint8_t>::format()) {
    depth = CV_8U;
  } else if (info.format == py::format_descriptor<uint16_t>::format()) {
    depth = CV_16U;
  } else {
    throw py::type_error("image: dtype must be uint8 or uint16, not " +
                         std::string(py::str(array.dtype())));
  }
  if (info.ndim != 2 && info.ndim != 3)
    throw py::value_error("image: must be H x W or H x W x C, not " +
                          std::to_string(info.ndim) + "-dimensional");
  const int channels = info.ndim == 3 ? static_cast<int>(info.shape[2]) : 1;
  if (channels != 1 && channels != 3 && channels != 4)
    throw py::value_error("image: 1, 3 or 4 channels, not " +
                          std::to_string(channels));
  if (info.shape[0] < 1 || info.shape[1] < 1)
    throw py::value_error("image: empty");
  const py::ssize_t item = info.itemsize;
  const bool packed = info.strides[1] == item * channels &&
                      (info.ndim == 2 || info.strides[2] == item) &&
                      info.strides[0] >= info.shape[1] * item * channels;
  if (!packed)
    throw py::value_error(
        "image: its pixels are not contiguous within rows (a transposed or "
        "strided view); pass numpy.ascontiguousarray(image)");
  return cv::Mat(static_cast<int>(info.shape[0]),
                 static_cast<int>(info.shape[1]), CV_MAKETYPE(depth, channels),
                 info.ptr, static_cast<size_t>(info.strides[0]));
}

// An image read in place and the camera for its size: rescaled from
// another size, a RuntimeError for another aspect ratio (as scm-detect).
std::pair<cv::Mat, CameraIntrinsics> ImageAndCamera(
    const py::array& image, const CameraIntrinsics& camera) {
  cv::Mat mat = MatOfArray(image);
  const CameraIntrinsics c =
      CalibrationForImage(camera, mat.cols, mat.rows, "camera");
  return {std::move(mat), c};
}

// A loaded model, shared by the Python objects that hold it.
struct PyModel {
  std::shared_ptr<const ObjectModel> model;
  int object_id = 0;  // From a catalog; 0: none.
};

py::array_t<double> Matrix3(const Eigen::Matrix3d& m) {
  py::array_t<double> out({3, 3});
  auto r = out.mutable_unchecked<2>();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = m(i, j);
  return out;
}

py::array_t<double> Vector(const double* v, int n) {
  py::array_t<double> out(n);
  auto r = out.mutable_unchecked<1>();
  for (int i = 0; i < n; ++i) r(i) = v[i];
  return out;
}

// One detection as a plain Python object (the pose as numpy arrays).
py::dict DetectionDict(const Detection& d) {
  py::dict out;
  out["model"] = d.model_name;
  out["model_index"] = d.model_index;
  const Eigen::Matrix3d r = d.cam_from_object.rotation.toRotationMatrix();
  out["R"] = Matrix3(r);
  out["t"] = Vector(d.cam_from_object.translation.data(), 3);
  const Eigen::Quaterniond& q = d.cam_from_object.rotation;
  const double wxyz[4] = {q.w(), q.x(), q.y(), q.z()};
  out["quaternion_wxyz"] = Vector(wxyz, 4);
  out["score"] = d.score;
  out["confidence"] = d.confidence;
  out["inliers"] = d.num_inliers;
  out["matches"] = d.num_matches;
  out["gated"] = d.num_gated;
  out["reproj_px"] = d.mean_reproj_px;
  out["rotation_std_deg"] = d.rotation_std_deg;
  out["translation_std_ratio"] = d.translation_std_ratio;
  out["surface_support"] = d.surface_support;
  out["guided"] = d.guided;
  out["tracked"] = d.tracked;
  out["flow"] = d.flow;
  py::array_t<float> pixels(
      {static_cast<py::ssize_t>(d.inlier_pixels.size()), py::ssize_t{2}});
  auto p = pixels.mutable_unchecked<2>();
  for (size_t i = 0; i < d.inlier_pixels.size(); ++i) {
    p(i, 0) = d.inlier_pixels[i].x();
    p(i, 1) = d.inlier_pixels[i].y();
  }
  out["inlier_pixels"] = pixels;
  return out;
}

py::list DetectionList(const DetectionReport& report) {
  py::list out;
  for (const Detection& d : report.detections) out.append(DetectionDict(d));
  return out;
}

DetectorOptions::CoarseFirst ParseCoarseFirst(const std::string& name) {
  if (name == "auto") return DetectorOptions::CoarseFirst::kAuto;
  if (name == "on") return DetectorOptions::CoarseFirst::kOn;
  if (name == "off") return DetectorOptions::CoarseFirst::kOff;
  throw py::value_error("coarse_first: 'auto', 'on' or 'off', not '" + name +
                        "'");
}

// The detector and the models it was made from.
class PyDetector {
 public:
  PyDetector(const std::vector<PyModel>& models, double min_confidence,
             int max_instances, double ratio, const std::string& coarse_first,
             std::optional<int> first_octave, bool gating, bool guided) {
    if (models.empty()) throw py::value_error("Detector: no models");
    DetectorOptions options;
    options.min_confidence = min_confidence;
    options.max_instances = max_instances;
    options.max_ratio = ratio;
    options.coarse_first = ParseCoarseFirst(coarse_first);
    if (first_octave && (*first_octave < -1 || *first_octave > 4))
      throw py::value_error("first_octave: from -1 to 4");
    options.first_octave = first_octave;
    options.gating.enabled = gating;
    options.guided.enabled = guided;
    std::vector<ObjectModel> copies;
    for (const PyModel& m : models) copies.push_back(*m.model);
    detector_ = std::make_unique<Detector>(std::move(copies), options);
  }

  // The image's detections (ImageAndCamera).
  DetectionReport Detect(const py::array& image,
                         const CameraIntrinsics& camera) const {
    const auto [mat, c] = ImageAndCamera(image, camera);
    py::gil_scoped_release release;
    return detector_->Detect(mat, c);
  }

  const Detector& detector() const { return *detector_; }

 private:
  std::unique_ptr<Detector> detector_;
};

class PyTracker {
 public:
  explicit PyTracker(const PyDetector& detector)
      : tracker_(detector.detector(), FlowTrackingOptions()) {}
  DetectionReport Next(const py::array& image, const CameraIntrinsics& camera) {
    const auto [mat, c] = ImageAndCamera(image, camera);
    py::gil_scoped_release release;
    return tracker_.Next(mat, c);
  }
  void Reset() { tracker_.Reset(); }
  int flow_frames() const { return tracker_.flow_frames(); }
  int detector_frames() const { return tracker_.detector_frames(); }

 private:
  SequenceTracker tracker_;
};

PyModel LoadModel(const std::string& path) {
  PyModel m;
  m.model = std::make_shared<const ObjectModel>(ReadModel(path));
  return m;
}

// A catalog's models, named as in it (its detections' names).
std::vector<PyModel> LoadCatalog(const std::string& path) {
  const Catalog catalog = ReadCatalog(path);
  std::vector<PyModel> out;
  for (const CatalogEntry& e : catalog.objects) {
    ObjectModel model = ReadModel(e.model);
    model.name = e.name;
    PyModel m;
    m.model = std::make_shared<const ObjectModel>(std::move(model));
    m.object_id = e.id;
    out.push_back(std::move(m));
  }
  return out;
}

py::dict Build(const std::string& images, const std::string& out,
               const std::string& camera, const std::string& masks,
               const std::string& name, bool force,
               const std::function<void(const std::string&)>& progress) {
  BuildOptions options;
  options.images_dir = images;
  options.out = out;
  options.camera_path = camera;
  options.masks_dir = masks;
  options.name = name;
  options.force = force;
  options.Check();
  // Progress lines reach the callback with the GIL held; the first
  // exception it raises is raised again when the build returns.
  std::unique_ptr<py::error_already_set> raised;
  auto say = [&](const std::string& line) {
    if (!progress) return;
    py::gil_scoped_acquire acquire;
    if (raised) return;
    try {
      progress(line);
    } catch (py::error_already_set& e) {
      raised = std::make_unique<py::error_already_set>(std::move(e));
    }
  };
  BuildReport report;
  {
    py::gil_scoped_release release;
    report = RunBuild(options, say);
  }
  if (raised) throw std::move(*raised);
  py::dict d;
  d["images"] = report.num_images;
  d["registered"] = report.num_registered;
  d["points"] = report.num_points;
  d["views"] = report.num_views;
  d["mean_track_length"] = report.mean_track_length;
  d["mean_reproj_error_px"] = report.mean_reproj_error_px;
  d["model_bytes"] = report.model_bytes;
  d["seconds"] = report.total_s;
  d["units"] = report.units;
  d["scale_source"] = report.scale_source;
  d["workspace"] = report.workspace;
  return d;
}

}  // namespace
}  // namespace scm

PYBIND11_MODULE(_siftcloud, m) {
  using namespace scm;
  m.doc() =
      "siftcloud: find a known object in an image and measure its 6-DoF "
      "pose (SIFT models built by structure from motion).";

  py::class_<CameraIntrinsics>(m, "Camera",
                               "Pinhole intrinsics with OpenCV's five "
                               "distortion coefficients (k1 k2 p1 p2 k3).")
      .def(py::init([](double fx, double fy, double cx, double cy, int width,
                       int height, std::array<double, 5> distortion) {
             CameraIntrinsics c;
             c.fx = fx, c.fy = fy, c.cx = cx, c.cy = cy;
             c.width = width, c.height = height;
             c.distortion = distortion;
             if (!(fx > 0) || !(fy > 0) || width < 1 || height < 1)
               throw py::value_error(
                   "Camera: fx, fy must be positive and width, height at "
                   "least 1");
             return c;
           }),
           py::arg("fx"), py::arg("fy"), py::arg("cx"), py::arg("cy"),
           py::arg("width"), py::arg("height"),
           py::arg("distortion") = std::array<double, 5>{0, 0, 0, 0, 0})
      .def_readonly("fx", &CameraIntrinsics::fx)
      .def_readonly("fy", &CameraIntrinsics::fy)
      .def_readonly("cx", &CameraIntrinsics::cx)
      .def_readonly("cy", &CameraIntrinsics::cy)
      .def_readonly("width", &CameraIntrinsics::width)
      .def_readonly("height", &CameraIntrinsics::height)
      .def_readonly("distortion", &CameraIntrinsics::distortion)
      .def("matrix",
           [](const CameraIntrinsics& c) {
             Eigen::Matrix3d k;
             k << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1;
             return Matrix3(k);
           })
      .def("__repr__", [](const CameraIntrinsics& c) {
        return "Camera(" + DescribeIntrinsics(c) + ")";
      });
  m.def("read_camera", &ReadCalibration, py::arg("path"),
        "Reads an OpenCV calibration file (YAML/XML), as --camera does.");

  py::class_<PyModel>(m, "Model", "A model file's object, loaded.")
      .def_property_readonly("name",
                             [](const PyModel& p) { return p.model->name; })
      .def_property_readonly("object_id",
                             [](const PyModel& p) { return p.object_id; })
      .def_property_readonly("num_points",
                             [](const PyModel& p) {
                               return static_cast<int>(p.model->points.size());
                             })
      .def_property_readonly("num_views",
                             [](const PyModel& p) {
                               return static_cast<int>(p.model->views.size());
                             })
      .def_property_readonly("units",
                             [](const PyModel& p) { return p.model->units; })
      .def_property_readonly(
          "bbox",
          [](const PyModel& p) {
            const Eigen::Vector3d lo = p.model->bbox_min.cast<double>();
            const Eigen::Vector3d hi = p.model->bbox_max.cast<double>();
            return std::make_pair(Vector(lo.data(), 3), Vector(hi.data(), 3));
          })
      .def("__repr__", [](const PyModel& p) {
        return "Model('" + p.model->name + "', " +
               std::to_string(p.model->points.size()) + " points)";
      });
  m.def("load_model", &LoadModel, py::arg("path"),
        "Loads a model file (.scm); RuntimeError naming the file when it "
        "cannot be read.");
  m.def("load_catalog", &LoadCatalog, py::arg("path"),
        "Loads every model of a catalog manifest or folder, named as in it.");

  // scm-detect's defaults.
  const DetectorOptions defaults;
  py::class_<PyDetector>(m, "Detector",
                         "Finds the models in single images. detect() "
                         "releases the GIL: threads with their own detectors "
                         "(or sharing one) run in parallel.")
      .def(py::init<const std::vector<PyModel>&, double, int, double,
                    const std::string&, std::optional<int>, bool, bool>(),
           py::arg("models"), py::kw_only(),
           py::arg("min_confidence") = defaults.min_confidence,
           py::arg("max_instances") = defaults.max_instances,
           py::arg("ratio") = defaults.max_ratio,
           py::arg("coarse_first") = "auto",
           py::arg("first_octave") = py::none(),
           py::arg("gating") = defaults.gating.enabled,
           py::arg("guided") = defaults.guided.enabled)
      .def(
          "detect",
          [](const PyDetector& d, const py::array& image,
             const CameraIntrinsics& camera) {
            return DetectionList(d.Detect(image, camera));
          },
          py::arg("image"), py::arg("camera"),
          "The detections (dicts, best first) in an image: uint8 or uint16, "
          "H x W gray or H x W x 3 BGR (as cv2 reads it). Empty: absent.")
      .def(
          "detect_report",
          [](const PyDetector& d, const py::array& image,
             const CameraIntrinsics& camera) {
            const DetectionReport r = d.Detect(image, camera);
            py::dict out;
            out["detections"] = DetectionList(r);
            out["num_features"] = r.num_features;
            out["timing_ms"] = r.timing_ms;
            return out;
          },
          py::arg("image"), py::arg("camera"),
          "detect() with the frame's feature count and stage times (ms).");

  py::class_<PyTracker>(m, "SequenceTracker",
                        "Tracks the detector's models through a sequence "
                        "(optical flow, local search, full detection when "
                        "those are weak), as scm-detect --track.")
      .def(py::init<const PyDetector&>(), py::arg("detector"),
           py::keep_alive<1, 2>())
      .def(
          "next",
          [](PyTracker& t, const py::array& image,
             const CameraIntrinsics& camera) {
            return DetectionList(t.Next(image, camera));
          },
          py::arg("image"), py::arg("camera"))
      .def("reset", &PyTracker::Reset)
      .def_property_readonly("flow_frames", &PyTracker::flow_frames)
      .def_property_readonly("detector_frames", &PyTracker::detector_frames);

  m.def("build", &Build, py::arg("images"), py::arg("out"), py::kw_only(),
        py::arg("camera") = "", py::arg("masks") = "", py::arg("name") = "",
        py::arg("force") = false, py::arg("progress") = nullptr,
        "Builds a model from a folder of photos, as scm-build --images: "
        "progress lines go to progress(line); returns the build's figures.");
}
