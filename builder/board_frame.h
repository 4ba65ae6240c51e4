#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "builder/object_frame.h"
#include "common/board.h"
#include "common/camera.h"
#include "common/rigid3.h"

namespace scm {

struct BoardFrameOptions {
  // A registered image counts as a board view with this many board points.
  int min_points_per_view = 6;
  // Fewer board views than this is a failure ("board not found").
  int min_views = 3;
  // Board points (triangulated, consistent with the fit) needed.
  int min_board_points = 8;
  // An observation further than this from its triangulated point is
  // dropped, pixels.
  double max_reproj_error_px = 2.0;
  // A board point needs rays at least this far apart, degrees.
  double min_triangulation_deg = 2.0;
  // Model points lower than this above the board's surface (the board, the
  // turntable or table under it, anything below) are not the object's, mm.
  double clearance_mm = 3.0;
  // The object stands on the board: points further out than this fraction
  // of the page's larger side beyond its outline are not the object's.
  double region_margin = 0.5;
  // Points at least this high above the board (clear of the board, the
  // table and their noise) outline the object's footprint; lower points
  // outside that footprint (grown by footprint_margin of its size) are
  // left out, mm.
  double footprint_height_mm = 15.0;
  double footprint_margin = 0.1;
  // A board view whose rotation from the board alone differs from the
  // reconstruction's by more than this is reported, degrees.
  double max_rotation_disagreement_deg = 1.0;
  // A reconstruction this far from the board is wrong and the build fails:
  // the board's points fit with an RMS residual above max_residual_squares
  // of a square, or the photos' rotations from the board alone differ from
  // the reconstruction's by more than max_median_disagreement_deg
  // (median).
  double max_residual_squares = 0.1;
  double max_median_disagreement_deg = 5.0;

  void Check() const;
};

// One registered training image and what the board detector found in it.
struct BoardView {
  std::string name;
  Rigid3d cam_from_world;
  CameraIntrinsics camera;
  BoardDetection detection;
};

struct BoardFit {
  // The board frame (BoardSpec corners, mm) in the reconstruction.
  Sim3d world_from_board;
  int num_views = 0;           // Images with enough board points.
  int num_points = 0;          // Board points in the fit.
  int num_observations = 0;    // Their observations.
  double rms_residual_mm = 0;  // Triangulated points against the board.
  // Each board view's rotation from the board alone (PnP) against the
  // reconstruction's: median and worst, degrees, and the views beyond
  // max_rotation_disagreement_deg.
  double rotation_median_deg = 0, rotation_max_deg = 0;
  std::vector<std::string> disagreeing_views;
};

// Triangulates the board's points with the reconstruction's cameras and fits
// the board to them (a similarity with outlier rejection), so the board's
// millimetres give the reconstruction its scale. Throws std::runtime_error
// with a message naming what is missing when the board is seen in fewer
// than min_views images or too few of its points triangulate.
BoardFit FitBoard(const std::vector<BoardView>& views, const BoardSpec& spec,
                  const BoardFrameOptions& options);

// The object frame the board defines: origin on the board's surface under
// the centre of the object's footprint, z up out of the board (towards the
// cameras), x along the board's x axis, millimetres. The footprint is the
// box of the 2nd to 98th percentiles, along the board's axes, of the points
// higher than footprint_height_mm within the board's region. `keep[i]` is
// set false for points that are not the object's: lower than clearance_mm
// above the board, outside its region, or low and outside the footprint.
ObjectFrame ObjectFrameFromBoard(const BoardFit& fit,
                                 const std::vector<Eigen::Vector3d>& points,
                                 const std::vector<BoardView>& views,
                                 const BoardSpec& spec,
                                 const BoardFrameOptions& options,
                                 std::vector<bool>* keep);

}  // namespace scm
