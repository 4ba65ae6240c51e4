#pragma once

#include <string>

#include "builder/colmap_model.h"

namespace scm {

// A rectangle drawn on one training photo around the object: the object
// without its surroundings where the photos cannot tell them apart (a toy
// among books on a chair, which every camera looks at alike).
struct ObjectRect {
  std::string image;  // The photo's file name.
  // Pixels of that photo, the top-left corner and the size (OpenCV's
  // convention: the top-left pixel's centre is 0, 0).
  double x = 0, y = 0, width = 0, height = 0;

  // Throws std::invalid_argument for an empty name or size.
  void Check() const;
};

struct ObjectRegionReport {
  int kept = 0;     // Points left.
  int total = 0;    // Points before.
  int in_rect = 0;  // Of them, projecting inside the rectangle.
  double near = 0;  // The depth slab kept, in the photo's camera
  double far = 0;   // (model units).
  // Of the points in the rectangle and slab, those on the supporting plane
  // (a table, a turntable) removed; false when no plane qualifies.
  bool plane_found = false;
  int on_plane = 0;
};

// Keeps the points of `model` on the object the rectangle outlines: in
// front of the photo's camera, projecting inside the rectangle, and within
// the depth the object can occupy there. That depth comes from the points
// the photo itself observes inside the rectangle (mostly the object's
// visible surface): from their median depth less the rectangle's half
// diagonal back-projected to it, to that median plus 1.5 times it (the
// object's far side), less the points on the supporting plane: the plane
// that RANSAC finds through the most of all the points (within 1% of the
// median depth), when it holds a quarter of them or more and more of them
// outside the rectangle's region than inside (a table reaches beyond the
// object, the object's own face does not). Other points are
// removed, and their observations in the images set to -1. Throws
// std::runtime_error naming the photo when it is not in the reconstruction, the
// rectangle lies outside it, or no point it observes falls inside.
ObjectRegionReport KeepInsideRect(const ObjectRect& rect, SfmModel* model);

// Without masks or a rectangle: the table under an object photographed by
// walking around it, which can hold most of the reconstruction's points.
struct SupportPlaneReport {
  bool found = false;
  int removed = 0;  // Points on it, removed.
  int total = 0;
  int on_plane = 0;  // Points on the best plane, removed or not.
  // Its points' spread (median distance from their median) over the spread
  // of the points off it, both near the cameras' focus.
  double spread_ratio = 0;
  double camera_side_fraction = 0;  // Cameras on the side most are on.
};

// Removes the supporting plane's points from `model` (their observations
// set to -1): the plane RANSAC finds through the most points, within 1% of
// the median camera-to-points distance, when it holds a quarter of the
// points or more, nine tenths of the cameras look at it from one side (a
// support seen from above, not one of the object's faces seen all around),
// near what the cameras look at (within the median camera distance of
// their optical axes' convergence) its points spread at least 1.25 times
// as far as the others (a table reaches beyond the object; a face of a box
// seen from one side does not), and at least 30 points are left off it.
// Nothing is removed otherwise.
SupportPlaneReport RemoveSupportingPlane(SfmModel* model);

}  // namespace scm
