#include "common/board.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/crc32.h"
#include "common/file_util.h"
#include "common/image_io.h"
#include "common/text_tree.h"

namespace scm {
namespace {

// Board files are a few hundred bytes.
constexpr size_t kMaxBoardBytes = 64 << 10;

struct DictionaryName {
  const char* name;
  cv::aruco::PREDEFINED_DICTIONARY_NAME id;
};

constexpr DictionaryName kDictionaries[] = {
    {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
    {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
    {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
    {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
    {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
    {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
    {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
    {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
    {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
    {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
    {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
    {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
};

int DictionarySize(const std::string& name) {
  const size_t underscore = name.rfind('_');
  return std::stoi(name.substr(underscore + 1));
}

cv::Ptr<cv::aruco::Dictionary> Dictionary(const std::string& name) {
  for (const DictionaryName& d : kDictionaries) {
    if (name == d.name) return cv::aruco::getPredefinedDictionary(d.id);
  }
  throw std::invalid_argument("board: unknown dictionary '" + name + "'");
}

cv::Ptr<cv::aruco::CharucoBoard> MakeBoard(const BoardSpec& spec) {
  return cv::aruco::CharucoBoard::create(
      spec.squares_x, spec.squares_y, static_cast<float>(spec.square_mm),
      static_cast<float>(spec.marker_mm), Dictionary(spec.dictionary));
}

// The centre of a marker seen in perspective: where its diagonals cross
// (incidence survives projection, so this is the projected centre). A
// marker's corners found by thresholding sit too far in or out, but
// symmetrically, so the crossing is unbiased where the corners are not.
bool DiagonalIntersection(const std::vector<cv::Point2f>& q,
                          Eigen::Vector2d* centre) {
  const Eigen::Vector3d a0(q[0].x, q[0].y, 1), a1(q[2].x, q[2].y, 1);
  const Eigen::Vector3d b0(q[1].x, q[1].y, 1), b1(q[3].x, q[3].y, 1);
  const Eigen::Vector3d x = a0.cross(a1).cross(b0.cross(b1));
  if (std::abs(x.z()) < 1e-9) return false;
  *centre = x.head<2>() / x.z();
  return centre->allFinite();
}

void PutU32(std::string* s, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8)
    s->push_back(static_cast<char>((v >> shift) & 0xff));
}

}  // namespace

void BoardSpec::Check() const {
  if (squares_x < 3 || squares_y < 3 || squares_x > 40 || squares_y > 40) {
    throw std::invalid_argument("board: squares must be 3 to 40 per side");
  }
  if (!(square_mm > 0 && square_mm < 1000)) {
    throw std::invalid_argument("board: square_mm must be in (0, 1000)");
  }
  if (!(marker_mm > 0 && marker_mm < square_mm)) {
    throw std::invalid_argument(
        "board: marker_mm must be positive and smaller than square_mm");
  }
  if (!(margin_mm >= 0 && margin_mm < 1000)) {
    throw std::invalid_argument("board: margin_mm must be in [0, 1000)");
  }
  if (dpi < 30 || dpi > 2400) {
    throw std::invalid_argument("board: dpi must be in [30, 2400]");
  }
  bool known = false;
  for (const DictionaryName& d : kDictionaries) known |= dictionary == d.name;
  if (!known) {
    throw std::invalid_argument("board: unknown dictionary '" +
                                Printable(dictionary) + "'");
  }
  // Markers fill the white squares: about half of all squares.
  const int markers = squares_x * squares_y / 2;
  if (markers > DictionarySize(dictionary)) {
    throw std::invalid_argument("board: " + std::to_string(markers) +
                                " markers do not fit in " + dictionary +
                                "; use a larger dictionary");
  }
}

Eigen::Vector3d BoardSpec::Corner(int id) const {
  const int nx = squares_x - 1;
  return Eigen::Vector3d((id % nx + 1) * square_mm, (id / nx + 1) * square_mm,
                         0.0);
}

Eigen::Vector3d BoardSpec::Centre() const {
  return Eigen::Vector3d(WidthMm() / 2, HeightMm() / 2, 0.0);
}

std::vector<std::string> BoardDictionaryNames() {
  std::vector<std::string> names;
  for (const DictionaryName& d : kDictionaries) names.push_back(d.name);
  return names;
}

BoardSpec ParseBoard(const std::string& contents, const std::string& path) {
  if (contents.size() > kMaxBoardBytes) {
    throw std::runtime_error(path + ": too large for a board file");
  }
  if (contents.find('\0') != std::string::npos) {
    throw std::runtime_error(path + ": binary data in a board file");
  }
  TextNode root;
  try {
    root = ParseTextTree(contents);
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(path + ": cannot parse board file: " + e.what());
  }
  auto scalar = [&](const std::string& key) -> const std::string& {
    const TextNode* n = root.Find(key);
    if (!n || n->kind != TextNode::Kind::kScalar) {
      throw std::runtime_error(path + ": missing '" + key + "'");
    }
    return n->scalar;
  };
  auto number = [&](const std::string& key) {
    double v = 0;
    if (!ParseTextNumber(scalar(key), &v) || !std::isfinite(v)) {
      throw std::runtime_error(path + ": '" + key + "' must be a number");
    }
    return v;
  };
  auto integer = [&](const std::string& key) {
    const double v = number(key);
    if (v != std::floor(v) || std::abs(v) > 1e6) {
      throw std::runtime_error(path + ": '" + key + "' must be an integer");
    }
    return static_cast<int>(v);
  };
  const TextNode* type = root.Find("type");
  if (!type || type->kind != TextNode::Kind::kScalar ||
      type->scalar != "charuco") {
    throw std::runtime_error(path +
                             ": not a board file (expected 'type: charuco', "
                             "as scm-board writes it)");
  }
  BoardSpec spec;
  spec.squares_x = integer("squares_x");
  spec.squares_y = integer("squares_y");
  spec.square_mm = number("square_mm");
  spec.marker_mm = number("marker_mm");
  spec.dictionary = scalar("dictionary");
  if (root.Find("margin_mm")) spec.margin_mm = number("margin_mm");
  if (root.Find("dpi")) spec.dpi = integer("dpi");
  try {
    spec.Check();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  return spec;
}

BoardSpec ReadBoard(const std::string& path) {
  return ParseBoard(ReadFileBytes(path), path);
}

void WriteBoard(const std::string& path, const BoardSpec& spec) {
  spec.Check();
  std::ostringstream out;
  out.precision(10);
  out << "%YAML:1.0\n---\n"
      << "# ChArUco board written by scm-board. Print the PNG at 100% scale,\n"
      << "# measure a chessboard square and correct square_mm and marker_mm\n"
      << "# if the printer scaled it.\n"
      << "type: charuco\n"
      << "squares_x: " << spec.squares_x << "\n"
      << "squares_y: " << spec.squares_y << "\n"
      << "square_mm: " << spec.square_mm << "\n"
      << "marker_mm: " << spec.marker_mm << "\n"
      << "dictionary: " << spec.dictionary << "\n"
      << "margin_mm: " << spec.margin_mm << "\n"
      << "dpi: " << spec.dpi << "\n";
  WriteFileAtomic(path, out.str());
}

cv::Mat DrawBoard(const BoardSpec& spec, double pixels_per_mm) {
  spec.Check();
  if (!(pixels_per_mm > 0)) {
    throw std::invalid_argument("board: pixels per mm must be positive");
  }
  const int board_w =
      static_cast<int>(std::lround(spec.WidthMm() * pixels_per_mm));
  const int board_h =
      static_cast<int>(std::lround(spec.HeightMm() * pixels_per_mm));
  const int margin =
      static_cast<int>(std::lround(spec.margin_mm * pixels_per_mm));
  if (static_cast<double>(board_w + 2 * margin) * (board_h + 2 * margin) >
      2.5e8) {
    throw std::invalid_argument("board: page image over 250 megapixels");
  }
  cv::Mat board;
  MakeBoard(spec)->draw(cv::Size(board_w, board_h), board, 0, 1);
  cv::Mat page(board_h + 2 * margin, board_w + 2 * margin, CV_8UC1,
               cv::Scalar(255));
  board.copyTo(page(cv::Rect(margin, margin, board_w, board_h)));
  return page;
}

std::string EncodeBoardPng(const BoardSpec& spec) {
  const cv::Mat page = DrawBoard(spec, spec.dpi / 25.4);
  std::vector<uchar> png;
  if (!cv::imencode(".png", page, png)) {
    throw std::runtime_error("board: PNG encoding failed");
  }
  // pHYs (pixels per metre, unit 1) right after the 8-byte signature and
  // the 25-byte IHDR chunk, as the PNG specification places it.
  std::string bytes(png.begin(), png.end());
  const uint32_t per_metre =
      static_cast<uint32_t>(std::lround(spec.dpi / 0.0254));
  std::string chunk = "pHYs";
  PutU32(&chunk, per_metre);
  PutU32(&chunk, per_metre);
  chunk.push_back('\1');
  std::string encoded;
  PutU32(&encoded, 9);
  encoded += chunk;
  PutU32(&encoded, Crc32(chunk.data(), chunk.size()));
  bytes.insert(33, encoded);
  return bytes;
}

BoardDetection DetectBoard(const cv::Mat& image, const BoardSpec& spec) {
  BoardDetection result;
  if (image.empty()) return result;
  cv::Mat gray;
  try {
    gray = ToGray8(image);
  } catch (const std::invalid_argument&) {
    return result;
  }
  const cv::Ptr<cv::aruco::CharucoBoard> board = MakeBoard(spec);
  cv::Ptr<cv::aruco::DetectorParameters> params =
      cv::aruco::DetectorParameters::create();
  // Contour refinement: with sub-pixel refinement (whose window reaches the
  // chessboard's corners next to a small marker) marker centres were off by
  // 0.14 px (median) and the chessboard corners interpolated from them by
  // up to 3 px on rendered turntable views; contours gave 0.10 px and left
  // the chessboard corners at 0.035 px (scene_test.cc).
  params->cornerRefinementMethod = cv::aruco::CORNER_REFINE_CONTOUR;
  std::vector<std::vector<cv::Point2f>> marker_corners, rejected;
  std::vector<int> marker_ids;
  cv::aruco::detectMarkers(gray, board->dictionary, marker_corners, marker_ids,
                           params, rejected);
  if (marker_ids.empty()) return result;
  cv::Ptr<cv::aruco::Board> as_board = board;
  cv::aruco::refineDetectedMarkers(gray, as_board, marker_corners, marker_ids,
                                   rejected);
  result.num_markers = static_cast<int>(marker_ids.size());
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, board,
                                       corners, ids);
  // OpenCV's chessboard corner interpolation reports corners half a pixel
  // down and right of the pixel-centre convention that its marker corners
  // (and the project) use, measured on drawn boards (board_test.cc); shift
  // them back.
  const int num_corners = spec.NumCorners();
  for (size_t i = 0; i < ids.size(); ++i) {
    if (ids[i] < 0 || ids[i] >= num_corners) continue;
    const cv::Point3f& p = board->chessboardCorners[ids[i]];
    result.corners.push_back(
        {ids[i], Eigen::Vector3d(p.x, p.y, p.z),
         Eigen::Vector2d(corners[i].x - 0.5, corners[i].y - 0.5)});
  }
  result.num_chessboard_corners = static_cast<int>(result.corners.size());
  for (size_t m = 0; m < marker_ids.size(); ++m) {
    const auto it =
        std::find(board->ids.begin(), board->ids.end(), marker_ids[m]);
    if (it == board->ids.end() || marker_corners[m].size() != 4) continue;
    Eigen::Vector2d centre;
    if (!DiagonalIntersection(marker_corners[m], &centre)) continue;
    const std::vector<cv::Point3f>& object =
        board->objPoints[it - board->ids.begin()];
    Eigen::Vector3d board_centre = Eigen::Vector3d::Zero();
    for (const cv::Point3f& p : object)
      board_centre += Eigen::Vector3d(p.x, p.y, p.z) / 4;
    result.corners.push_back(
        {num_corners + marker_ids[m], board_centre, centre});
  }
  return result;
}

namespace {

// The detected points as OpenCV's PnP takes them.
struct BoardCorrespondences {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
};

BoardCorrespondences Correspondences(const BoardDetection& detection) {
  BoardCorrespondences c;
  for (const BoardCorner& corner : detection.corners) {
    c.object.emplace_back(corner.board.x(), corner.board.y(), corner.board.z());
    c.image.emplace_back(corner.pixel.x(), corner.pixel.y());
  }
  return c;
}

// Whether the points span the board's plane: collinear points leave the
// rotation about their line free.
bool SpansPlane(const BoardDetection& detection) {
  const size_t n = detection.corners.size();
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const BoardCorner& c : detection.corners) mean += c.board.head<2>() / n;
  for (const BoardCorner& c : detection.corners) {
    const Eigen::Vector2d d = c.board.head<2>() - mean;
    scatter += d * d.transpose();
  }
  const Eigen::Vector2d spread =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(scatter).eigenvalues();
  return spread(0) > 1e-4 * spread(1);
}

// The camera matrix and distortion as OpenCV takes them.
struct OpenCvCamera {
  cv::Mat k;
  cv::Mat dist;
};

OpenCvCamera ToOpenCv(const CameraIntrinsics& camera) {
  OpenCvCamera cv_camera;
  cv::eigen2cv(camera.K(), cv_camera.k);
  cv_camera.dist = cv::Mat(1, 5, CV_64F);
  for (int i = 0; i < 5; ++i)
    cv_camera.dist.at<double>(i) = camera.distortion[i];
  return cv_camera;
}

// The points that pose (r, t) projects within max_error_px of their pixels.
std::vector<int> ReprojectionInliers(const BoardCorrespondences& points,
                                     const OpenCvCamera& camera,
                                     const cv::Mat& r, const cv::Mat& t,
                                     double max_error_px) {
  std::vector<cv::Point2d> projected;
  cv::projectPoints(points.object, r, t, camera.k, camera.dist, projected);
  std::vector<int> in;
  for (size_t i = 0; i < points.image.size(); ++i) {
    const cv::Point2d d = projected[i] - points.image[i];
    if (d.dot(d) <= max_error_px * max_error_px)
      in.push_back(static_cast<int>(i));
  }
  return in;
}

// The largest inlier set of 200 RANSAC samples of four points, each solved
// by planar PnP (IPPE); seeded by the point count, so repeatable. May throw
// cv::Exception.
std::vector<int> RansacInliers(const BoardCorrespondences& points,
                               const OpenCvCamera& camera,
                               double max_error_px) {
  const size_t n = points.object.size();
  std::mt19937 rng(static_cast<uint32_t>(n) * 7919u + 1u);
  std::uniform_int_distribution<size_t> pick(0, n - 1);
  std::vector<int> best;
  for (int iteration = 0; iteration < 200; ++iteration) {
    std::vector<size_t> sample;
    while (sample.size() < 4) {
      const size_t i = pick(rng);
      if (std::find(sample.begin(), sample.end(), i) == sample.end())
        sample.push_back(i);
    }
    std::vector<cv::Point3d> o;
    std::vector<cv::Point2d> q;
    for (size_t i : sample) {
      o.push_back(points.object[i]);
      q.push_back(points.image[i]);
    }
    cv::Mat r, t;
    if (!cv::solvePnP(o, q, camera.k, camera.dist, r, t, false,
                      cv::SOLVEPNP_IPPE))
      continue;
    std::vector<int> in =
        ReprojectionInliers(points, camera, r, t, max_error_px);
    if (in.size() > best.size()) best = std::move(in);
    if (best.size() == n) break;
  }
  return best;
}

// OpenCV's pose (rotation vector, translation).
struct OpenCvPose {
  cv::Mat rvec;
  cv::Mat tvec;
};

// IPPE, then Levenberg-Marquardt, on the inliers; nullopt when IPPE fails.
// May throw cv::Exception.
std::optional<OpenCvPose> RefineOnInliers(const BoardCorrespondences& points,
                                          const OpenCvCamera& camera,
                                          const std::vector<int>& inliers) {
  std::vector<cv::Point3d> object_in;
  std::vector<cv::Point2d> image_in;
  for (int i : inliers) {
    object_in.push_back(points.object[i]);
    image_in.push_back(points.image[i]);
  }
  OpenCvPose pose;
  if (!cv::solvePnP(object_in, image_in, camera.k, camera.dist, pose.rvec,
                    pose.tvec, false, cv::SOLVEPNP_IPPE)) {
    return std::nullopt;
  }
  cv::solvePnPRefineLM(object_in, image_in, camera.k, camera.dist, pose.rvec,
                       pose.tvec);
  return pose;
}

// The pose as cam_from_board; nullopt unless the board lies in front of
// the camera.
std::optional<Rigid3d> ToRigid3d(const OpenCvPose& cv_pose) {
  const cv::Mat& rvec = cv_pose.rvec;
  const cv::Mat& tvec = cv_pose.tvec;
  const Eigen::Vector3d r(rvec.at<double>(0), rvec.at<double>(1),
                          rvec.at<double>(2));
  Rigid3d pose;
  pose.rotation =
      r.norm() > 0
          ? Eigen::Quaterniond(Eigen::AngleAxisd(r.norm(), r.normalized()))
          : Eigen::Quaterniond::Identity();
  pose.translation = Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1),
                                     tvec.at<double>(2));
  if (!pose.translation.allFinite() || pose.translation.z() <= 0)
    return std::nullopt;
  return pose;
}

}  // namespace

std::optional<Rigid3d> EstimateBoardPose(const BoardDetection& detection,
                                         const CameraIntrinsics& camera,
                                         int min_points, double max_error_px) {
  const int enough = std::max(4, min_points);
  if (static_cast<int>(detection.corners.size()) < enough) return std::nullopt;
  if (!SpansPlane(detection)) return std::nullopt;
  const BoardCorrespondences points = Correspondences(detection);
  const OpenCvCamera cv_camera = ToOpenCv(camera);
  // Corners found on an occluding object's outline are outliers: RANSAC
  // over four-point planar PnP (IPPE) samples, then IPPE and
  // Levenberg-Marquardt on the inliers.
  std::optional<OpenCvPose> pose;
  try {
    const std::vector<int> inliers =
        RansacInliers(points, cv_camera, max_error_px);
    if (static_cast<int>(inliers.size()) < enough) return std::nullopt;
    pose = RefineOnInliers(points, cv_camera, inliers);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
  if (!pose) return std::nullopt;
  return ToRigid3d(*pose);
}

}  // namespace scm
