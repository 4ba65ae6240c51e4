#pragma once

// What the fuzz targets and their regression test share: how one fuzzer
// input becomes the reader's input, and the call of each reader. Every
// function here must either return normally or throw std::exception for a
// bad input; anything else (a crash, a sanitizer report, another exception
// type, running out of memory) is a bug.

#include <cstdint>
#include <string>

namespace scm::fuzz {

// Recomputes the section and header checksums of a model file in place
// (where the section table can be read), so that the fuzzer reaches the
// parser behind the CRC checks.
void FixModelChecksums(std::string* bytes);

// One input for the COLMAP binary model reader: the three files, each
// prefixed by its length (little-endian uint32), in the order cameras.bin,
// images.bin, points3D.bin. Splitting is total: missing bytes give shorter
// (possibly empty) files.
std::string PackColmapModel(const std::string& cameras,
                            const std::string& images,
                            const std::string& points);

// The readers under test; `data` is the fuzzer's input.
void ReadModelInput(const std::string& data);
void ReadCalibrationInput(const std::string& data);
void ReadColmapModelInput(const std::string& data);
// Writes `data` to a file in `scratch_dir` and reads it as a COLMAP
// database: cameras, images, each image's keypoints and descriptors, the
// matches between consecutive images and the verified geometries.
void ReadColmapDatabaseInput(const std::string& data,
                             const std::string& scratch_dir);

// The reader of a target named in fuzz/seeds.h (kTargets); `scratch_dir`
// is used by the database target only. Throws std::invalid_argument for an
// unknown target.
void ReadInput(const std::string& target, const std::string& data,
               const std::string& scratch_dir);

}  // namespace scm::fuzz
