#pragma once

// How far a detector's confidence can be trusted: a reliability table
// (confidence bins against the fraction of right poses in them), the
// expected calibration error, the area under the precision-recall curve,
// and the logistic fit that calibrates the confidence
// (detector/confidence.h).

#include <string>
#include <vector>

namespace scm {

// Logistic regression by Newton's method: weights w (the intercept first,
// then one per column of x) maximizing the log-likelihood of y (0 or 1)
// under p = sigmoid(w0 + w . x), minus l2 / 2 |w|^2 over the non-intercept
// weights (keeps the fit finite on separable data). Throws
// std::invalid_argument when x is empty, ragged or of another size than y.
std::vector<double> FitLogistic(const std::vector<std::vector<double>>& x,
                                const std::vector<int>& y, double l2 = 1e-3,
                                int max_iterations = 100);

struct ReliabilityBin {
  double low = 0, high = 0;  // Confidence range [low, high).
  int detections = 0;
  int correct = 0;
  double mean_confidence = 0;
};

struct CalibrationReport {
  std::vector<ReliabilityBin> bins;
  int detections = 0;  // Reported poses with a confidence.
  int correct = 0;
  int positives = 0;  // Frames with the object (the recall's denominator).
  // Sum over bins of |fraction correct - mean confidence|, weighted by the
  // bin's share of the detections.
  double expected_calibration_error = 0;
  // Precision against recall, detections ranked by confidence, as the
  // average precision (precision at each correct detection's rank, summed,
  // over the positives): 1 when every right pose outranks every wrong one
  // and every frame has one.
  double average_precision = 0;
};

// `confidence` and `correct` per reported pose (same length); `positives`
// the frames that show the object.
CalibrationReport Calibrate(const std::vector<double>& confidence,
                            const std::vector<int>& correct, int positives,
                            int num_bins = 10);

// The report as a markdown table with a summary line.
std::string CalibrationMarkdown(const CalibrationReport& report);

}  // namespace scm
