// scm-fuzz-seeds DIR: writes the fuzz targets' seed corpus (fuzz/seeds.h).
#include <exception>
#include <iostream>

#include "fuzz/seeds.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: scm-fuzz-seeds DIR\n";
    return 2;
  }
  try {
    const int n = scm::fuzz::WriteSeedCorpus(argv[1]);
    std::cerr << "scm-fuzz-seeds: wrote " << n << " seeds into " << argv[1]
              << "\n";
  } catch (const std::exception& e) {
    std::cerr << "scm-fuzz-seeds: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
