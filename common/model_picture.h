#pragma once

// scm-info --picture: a model drawn so that a person can check it without
// a 3D viewer: its points and training cameras from three directions (from
// above, from the front, and a three-quarter view), orthographic, the
// points coloured by how many training photos saw each (the track length,
// a colour scale in the legend) and nearer points drawn over farther ones;
// each camera a dot at its centre with a line along its viewing direction.

#include <opencv2/core.hpp>

#include "common/model.h"

namespace scm {

// Three panels of panel_px x panel_px side by side, with a title and a
// legend below (BGR, 8-bit). A model without points gives the panels with
// "no points". Throws std::invalid_argument for panel_px below 120.
cv::Mat DrawModelPicture(const ObjectModel& model, int panel_px = 480);

}  // namespace scm
