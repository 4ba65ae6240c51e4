#include "eval/calibration.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include <Eigen/Dense>

#include "common/strings.h"

namespace scm {

std::vector<double> FitLogistic(const std::vector<std::vector<double>>& x,
                                const std::vector<int>& y, double l2,
                                int max_iterations) {
  if (x.empty() || x.size() != y.size())
    throw std::invalid_argument(
        "FitLogistic: x and y differ in size or are empty");
  const int d = static_cast<int>(x[0].size()) + 1;
  Eigen::MatrixXd a(x.size(), d);
  Eigen::VectorXd t(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    if (static_cast<int>(x[i].size()) + 1 != d)
      throw std::invalid_argument("FitLogistic: rows differ in length");
    a(i, 0) = 1;
    for (int j = 1; j < d; ++j) a(i, j) = x[i][j - 1];
    t(i) = y[i] ? 1 : 0;
  }
  Eigen::VectorXd penalty = Eigen::VectorXd::Constant(d, l2);
  penalty(0) = 0;
  Eigen::VectorXd w = Eigen::VectorXd::Zero(d);
  for (int it = 0; it < max_iterations; ++it) {
    const Eigen::VectorXd p = (-(a * w)).array().exp().unaryExpr(
        [](double e) { return 1 / (1 + e); });
    const Eigen::VectorXd gradient =
        a.transpose() * (t - p) - penalty.cwiseProduct(w);
    const Eigen::VectorXd s = (p.array() * (1 - p.array())).matrix();
    Eigen::MatrixXd hessian = a.transpose() * s.asDiagonal() * a;
    hessian.diagonal() += penalty + Eigen::VectorXd::Constant(d, 1e-9);
    const Eigen::VectorXd step = hessian.ldlt().solve(gradient);
    if (!step.allFinite()) break;
    w += step;
    if (step.norm() < 1e-10 * (1 + w.norm())) break;
  }
  return std::vector<double>(w.data(), w.data() + d);
}

CalibrationReport Calibrate(const std::vector<double>& confidence,
                            const std::vector<int>& correct, int positives,
                            int num_bins) {
  if (confidence.size() != correct.size() || num_bins < 1)
    throw std::invalid_argument("Calibrate: bad input");
  CalibrationReport r;
  r.positives = positives;
  r.detections = static_cast<int>(confidence.size());
  for (int b = 0; b < num_bins; ++b) {
    ReliabilityBin bin;
    bin.low = static_cast<double>(b) / num_bins;
    bin.high = static_cast<double>(b + 1) / num_bins;
    r.bins.push_back(bin);
  }
  for (size_t i = 0; i < confidence.size(); ++i) {
    if (!std::isfinite(confidence[i]))
      throw std::invalid_argument("Calibrate: a confidence is not finite");
    const double c = std::clamp(confidence[i], 0.0, 1.0);
    ReliabilityBin& bin =
        r.bins[std::min(num_bins - 1, static_cast<int>(c * num_bins))];
    ++bin.detections;
    bin.correct += correct[i] != 0;
    bin.mean_confidence += c;
    r.correct += correct[i] != 0;
  }
  for (ReliabilityBin& bin : r.bins) {
    if (bin.detections == 0) continue;
    bin.mean_confidence /= bin.detections;
    r.expected_calibration_error +=
        std::abs(static_cast<double>(bin.correct) / bin.detections -
                 bin.mean_confidence) *
        bin.detections / std::max(1, r.detections);
  }
  // Average precision over the ranking by confidence (ties: wrong first,
  // so that a constant confidence earns no credit for order).
  std::vector<size_t> order(confidence.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (confidence[a] != confidence[b]) return confidence[a] > confidence[b];
    return correct[a] < correct[b];
  });
  int seen = 0, right = 0;
  double sum = 0;
  for (size_t i : order) {
    ++seen;
    if (correct[i]) {
      ++right;
      sum += static_cast<double>(right) / seen;
    }
  }
  r.average_precision = positives > 0 ? sum / positives : 0;
  return r;
}

std::string CalibrationMarkdown(const CalibrationReport& r) {
  std::ostringstream s;
  s << "| confidence | poses | right | fraction right | mean confidence |\n";
  s << "|------------|-------|-------|----------------|-----------------|\n";
  for (const ReliabilityBin& b : r.bins) {
    if (b.detections == 0) continue;
    s << Format("| %.1f-%.1f    | %5d | %5d | %14.3f | %15.3f |\n", b.low,
                b.high, b.detections, b.correct,
                static_cast<double>(b.correct) / b.detections,
                b.mean_confidence);
  }
  s << Format(
      "\nposes with a confidence: %d (%d right, %d wrong); expected "
      "calibration error %.3f; area under the precision-recall "
      "curve (average precision over %d frames with the object) "
      "%.3f\n",
      r.detections, r.correct, r.detections - r.correct,
      r.expected_calibration_error, r.positives, r.average_precision);
  return s.str();
}

}  // namespace scm
