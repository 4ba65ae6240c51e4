#pragma once

#include <optional>
#include <string>

namespace scm {

// What a JPEG's EXIF block says about the lens.
struct ExifFocal {
  std::optional<double> focal_length_mm;    // FocalLength (0x920A).
  std::optional<double> focal_length_35mm;  // FocalLengthIn35mmFilm (0xA405).
  std::optional<double> focal_plane_x_res;  // FocalPlaneXResolution (0xA20E)...
  int focal_plane_unit = 2;                 // ...per inch (2) or cm (3).
  std::optional<int> pixel_x_dimension;     // PixelXDimension (0xA002).
};

// Parses the EXIF block of a JPEG file in memory. Returns nullopt when there
// is none or it is malformed (never throws on bad bytes: EXIF is a hint).
std::optional<ExifFocal> ParseJpegExif(const std::string& bytes);

// The focal length in pixels for an image of width x height, from EXIF when
// it says enough: the 35 mm equivalent (f35 / 36 mm x the longer side), or
// the focal length with the focal-plane resolution. nullopt otherwise.
std::optional<double> ExifFocalLengthPx(const ExifFocal& exif, int width,
                                        int height);

// Reads the file and combines the two; nullopt for non-JPEG or no EXIF.
std::optional<double> ReadExifFocalLengthPx(const std::string& path, int width,
                                            int height);

}  // namespace scm
