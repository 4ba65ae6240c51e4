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

// The samples of the fit: per detection of a frame with the object, its
// figures, whether its pose was right, and the confidence it reported.
struct Samples {
  std::vector<std::vector<double>> x;
  std::vector<int> y;
  std::vector<double> reported;  // The CSVs' confidence column.
  int positives = 0;             // Frames with the object.
};

// The columns the fit reads; throws std::runtime_error naming the file when
// one is missing.
struct Columns {
  int present = -1, detected = -1, correct = -1, features = -1;
  int confidence = -1;
};

Columns ReadHeader(const std::string& path, const std::string& line) {
  const std::vector<std::string> header = SplitCsv(line);
  Columns c;
  for (int i = 0; i < static_cast<int>(header.size()); ++i) {
    if (header[i] == "object_present") c.present = i;
    if (header[i] == "detected") c.detected = i;
    if (header[i] == "correct") c.correct = i;
    if (header[i] == "confidence") c.confidence = i;
    if (header[i] == "confidence_features") c.features = i;
  }
  if (c.present < 0 || c.detected < 0 || c.correct < 0 || c.features < 0 ||
      c.confidence < 0) {
    throw std::runtime_error(
        path + ": not an scm-eval per-frame CSV with confidence_features");
  }
  return c;
}

// Adds one scm-eval --per-frame CSV's samples.
void ReadSamples(const std::string& path, Samples* samples) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::string line;
  std::getline(in, line);
  const Columns c = ReadHeader(path, line);
  int n = 1;
  while (std::getline(in, line)) {
    ++n;
    const std::vector<std::string> f = SplitCsv(line);
    if (static_cast<int>(f.size()) <= c.features)
      throw std::runtime_error(path + ":" + std::to_string(n) +
                               ": too few fields");
    if (f[c.present] != "1") continue;
    ++samples->positives;
    if (f[c.detected] != "1" || f[c.features].empty()) continue;
    std::vector<double> row;
    std::stringstream s(f[c.features]);
    double v = 0;
    while (s >> v) row.push_back(v);
    if (!samples->x.empty() && row.size() != samples->x[0].size())
      throw std::runtime_error(path + ":" + std::to_string(n) +
                               ": a different number of figures");
    samples->x.push_back(row);
    samples->y.push_back(f[c.correct] == "1");
    samples->reported.push_back(std::atof(f[c.confidence].c_str()));
  }
}

// Fits the weights and prints them with the fitted confidence's
// reliability table.
void PrintFit(const Samples& s, double l2) {
  const std::vector<double> w = scm::FitLogistic(s.x, s.y, l2);
  std::cout << "samples: " << s.x.size() << " detections ("
            << std::count(s.y.begin(), s.y.end(), 1) << " right) of "
            << s.positives << " frames with the object\n";
  std::cout << "weights (intercept first): {";
  for (size_t i = 0; i < w.size(); ++i)
    std::cout << (i ? ", " : "") << std::setprecision(6) << w[i];
  std::cout << "}\n\n";
  std::vector<double> confidence;
  for (const auto& row : s.x) {
    double z = w[0];
    for (size_t i = 0; i < row.size(); ++i) z += w[i + 1] * row[i];
    confidence.push_back(1 / (1 + std::exp(-z)));
  }
  std::cout << scm::CalibrationMarkdown(
      scm::Calibrate(confidence, s.y, s.positives));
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
    Samples samples;
    for (const std::string& path : paths) ReadSamples(path, &samples);
    if (samples.x.empty())
      throw std::runtime_error("no detections with figures");
    if (check) {
      std::cout << scm::CalibrationMarkdown(
          scm::Calibrate(samples.reported, samples.y, samples.positives));
      return 0;
    }
    PrintFit(samples, l2);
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
