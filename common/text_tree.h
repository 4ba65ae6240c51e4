#pragma once

#include <string>
#include <utility>
#include <vector>

namespace scm {

// A parsed tree of the text formats OpenCV's FileStorage writes (YAML, XML,
// JSON), as far as calibration files use them: maps, sequences and scalars.
// The project reads calibration files with this instead of OpenCV's own
// parser because that parser crashes on some malformed files (found by
// fuzzing, docs/RELIABILITY.md); this one is bounded (nesting depth, node
// count) and reports every problem as std::runtime_error.
struct TextNode {
  enum class Kind { kScalar, kMap, kSeq };
  Kind kind = Kind::kScalar;
  std::string scalar;                                 // kScalar
  std::vector<std::pair<std::string, TextNode>> map;  // kMap, in file order
  std::vector<TextNode> seq;                          // kSeq

  // The value of `key` in a map, or nullptr (also for non-maps).
  const TextNode* Find(const std::string& key) const;
};

// Limits on what ParseTextTree accepts.
inline constexpr int kMaxTextTreeDepth = 32;
inline constexpr size_t kMaxTextTreeNodes = 200000;

// Parses `contents`; the format is recognized from the first characters:
// '<' XML (an <opencv_storage> root or any single root element), '{' JSON,
// anything else the YAML subset OpenCV writes (block maps and sequences,
// flow [ ] and { }, quoted and plain scalars, tags such as !!opencv-matrix
// ignored, %YAML directives, --- markers, # comments). Throws
// std::runtime_error with a message that names the line where it can.
TextNode ParseTextTree(const std::string& contents);

// A whole scalar as a number ("6.0e+02", "0.", "-3", "+1"); false when the
// text is anything else.
bool ParseTextNumber(const std::string& text, double* value);

}  // namespace scm
