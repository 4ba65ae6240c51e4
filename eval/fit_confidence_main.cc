// scm-fit-confidence: fits the detector's calibrated confidence
// (detector/confidence.h) to scored detections: the per-frame CSVs of
// scm-eval, whose `confidence_features` and `correct` columns are the
// samples. Prints the weights, as detector/confidence.cc holds them, and
// the reliability table of the fitted confidence on the same samples.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>

#include <CLI/CLI.hpp>

#include "common/cli.h"
#include "common/file_util.h"
#include "eval/calibration.h"

namespace {

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream s(line);
  std::string field;
  while (std::getline(s, field, ',')) out.push_back(field);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

}  // namespace

int RunFitConfidence(int argc, char** argv) {
  CLI::App app{
      "scm-fit-confidence: fit the detector's confidence (a logistic model of "
      "the detections' figures) to scm-eval --per-frame CSVs"};
  std::vector<std::string> paths;
  double l2 = 1;
  app.add_option("csv", paths, "scm-eval --per-frame CSV files")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--l2", l2, "L2 penalty on the weights")
      ->check(scm::NonNegativeFinite())
      ->capture_default_str();
  bool check = false;
  app.add_flag("--check", check,
               "No fit: the reliability table of the CSVs' own `confidence` "
               "column (the detector's confidence, e.g. on real frames)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    std::vector<std::vector<double>> x;
    std::vector<int> y;
    std::vector<double> reported;  // The CSVs' confidence column.
    int positives = 0;
    for (const std::string& path : paths) {
      std::ifstream in(path);
      if (!in) throw std::runtime_error(path + ": cannot open");
      std::string line;
      std::getline(in, line);
      const std::vector<std::string> header = SplitCsv(line);
      int present = -1, detected = -1, correct = -1, features = -1;
      int confidence = -1;
      for (int i = 0; i < static_cast<int>(header.size()); ++i) {
        if (header[i] == "object_present") present = i;
        if (header[i] == "detected") detected = i;
        if (header[i] == "correct") correct = i;
        if (header[i] == "confidence") confidence = i;
        if (header[i] == "confidence_features") features = i;
      }
      if (present < 0 || detected < 0 || correct < 0 || features < 0 ||
          confidence < 0) {
        throw std::runtime_error(
            path + ": not an scm-eval per-frame CSV with confidence_features");
      }
      int n = 1;
      while (std::getline(in, line)) {
        ++n;
        const std::vector<std::string> f = SplitCsv(line);
        if (static_cast<int>(f.size()) <= features)
          throw std::runtime_error(path + ":" + std::to_string(n) +
                                   ": too few fields");
        if (f[present] != "1") continue;
        ++positives;
        if (f[detected] != "1" || f[features].empty()) continue;
        std::vector<double> row;
        std::stringstream s(f[features]);
        double v = 0;
        while (s >> v) row.push_back(v);
        if (!x.empty() && row.size() != x[0].size())
          throw std::runtime_error(path + ":" + std::to_string(n) +
                                   ": a different number of figures");
        x.push_back(row);
        y.push_back(f[correct] == "1");
        reported.push_back(std::atof(f[confidence].c_str()));
      }
    }
    if (x.empty()) throw std::runtime_error("no detections with figures");
    if (check) {
      std::cout << scm::CalibrationMarkdown(
          scm::Calibrate(reported, y, positives));
      return 0;
    }
    const std::vector<double> w = scm::FitLogistic(x, y, l2);
    std::cout << "samples: " << x.size() << " detections ("
              << std::count(y.begin(), y.end(), 1) << " right) of " << positives
              << " frames with the object\n";
    std::cout << "weights (intercept first): {";
    for (size_t i = 0; i < w.size(); ++i)
      std::cout << (i ? ", " : "") << std::setprecision(6) << w[i];
    std::cout << "}\n\n";
    std::vector<double> confidence;
    for (const auto& row : x) {
      double z = w[0];
      for (size_t i = 0; i < row.size(); ++i) z += w[i + 1] * row[i];
      confidence.push_back(1 / (1 + std::exp(-z)));
    }
    std::cout << scm::CalibrationMarkdown(
        scm::Calibrate(confidence, y, positives));
  } catch (const std::exception& e) {
    std::cerr << "scm-fit-confidence: error: " << scm::Printable(e.what())
              << "\n";
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-fit-confidence", RunFitConfidence, argc, argv);
}
