// scm-board: writes a printable ChArUco board and its description.
//
//   scm-board --out board.png [--squares 8,6] [--square-mm 30]
//             [--marker-mm 22] [--dictionary DICT_5X5_100] [--dpi 300]
//
// Lay the printed board flat on the turntable (or the table), put the object
// on it, photograph as usual and build with `scm-build --board board.yaml`.
#include <cstdio>
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>

#include "common/board.h"
#include "common/cli.h"
#include "common/file_util.h"

int RunBoard(int argc, char** argv) {
  namespace fs = std::filesystem;
  CLI::App app{
      "scm-board: write a printable ChArUco board (PNG that records its DPI) "
      "and the board description (YAML) that scm-build --board reads"};
  scm::BoardSpec spec;
  std::string out, yaml;
  std::vector<int> squares = {spec.squares_x, spec.squares_y};
  bool force = false;
  app.add_option("--out", out, "Board image to write (.png)")->required();
  app.add_option("--yaml", yaml,
                 "Board description to write (default: --out with .yaml)");
  app.add_option("--squares", squares, "Chessboard squares along x,y")
      ->delimiter(',')
      ->expected(2)
      ->capture_default_str();
  app.add_option("--square-mm", spec.square_mm, "Side of a square, mm")
      ->check(scm::PositiveFinite())
      ->capture_default_str();
  app.add_option("--marker-mm", spec.marker_mm,
                 "Side of a marker, mm (smaller than a square)")
      ->check(scm::PositiveFinite())
      ->capture_default_str();
  app.add_option("--dictionary", spec.dictionary, "ArUco marker dictionary")
      ->check(CLI::IsMember(scm::BoardDictionaryNames()))
      ->capture_default_str();
  app.add_option("--margin-mm", spec.margin_mm, "White margin, mm")
      ->check(scm::NonNegativeFinite())
      ->capture_default_str();
  app.add_option("--dpi", spec.dpi, "Resolution of the image, dots per inch")
      ->capture_default_str();
  app.add_flag("--force", force, "Overwrite existing files");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  spec.squares_x = squares[0];
  spec.squares_y = squares[1];
  if (yaml.empty()) yaml = fs::path(out).replace_extension(".yaml").string();
  if (fs::path(out).extension() != ".png") {
    std::cerr << "scm-board: error: --out must name a .png file\n";
    return 2;
  }
  try {
    spec.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << "scm-board: error: " << e.what() << "\n";
    return 2;
  }
  try {
    for (const std::string& path : {out, yaml}) {
      if (fs::exists(path) && !force) {
        throw std::runtime_error(path +
                                 ": already exists; pass --force to overwrite");
      }
    }
    scm::WriteFileAtomic(out, scm::EncodeBoardPng(spec));
    scm::WriteBoard(yaml, spec);
    const double page_w = spec.WidthMm() + 2 * spec.margin_mm;
    const double page_h = spec.HeightMm() + 2 * spec.margin_mm;
    std::fprintf(stderr,
                 "scm-board: %s: %dx%d squares of %.2f mm (markers %.2f mm, "
                 "%s), page %.1f x %.1f mm at %d dpi\n"
                 "scm-board: %s: board description for scm-build --board\n"
                 "scm-board: print at 100%% scale (no 'fit to page'), check "
                 "that a square measures %.2f mm, and correct square_mm and "
                 "marker_mm in the description if it does not\n",
                 out.c_str(), spec.squares_x, spec.squares_y, spec.square_mm,
                 spec.marker_mm, spec.dictionary.c_str(), page_w, page_h,
                 spec.dpi, yaml.c_str(), spec.square_mm);
  } catch (const std::exception& e) {
    std::cerr << "scm-board: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-board", RunBoard, argc, argv);
}
