#include "builder/exif.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>

namespace scm {
namespace {

// Bounds-checked reads from the TIFF block, in its byte order.
class Tiff {
 public:
  Tiff(const char* data, size_t size)
      : d_(reinterpret_cast<const uint8_t*>(data)), n_(size) {}
  bool Init() {
    if (n_ < 8) return false;
    if (d_[0] == 'I' && d_[1] == 'I') {
      little_ = true;
    } else if (d_[0] == 'M' && d_[1] == 'M') {
      little_ = false;
    } else {
      return false;
    }
    uint16_t magic = 0;
    return U16(2, &magic) && magic == 42;
  }
  bool U16(size_t at, uint16_t* v) const {
    if (at + 2 > n_) return false;
    *v = little_ ? static_cast<uint16_t>(d_[at] | d_[at + 1] << 8)
                 : static_cast<uint16_t>(d_[at] << 8 | d_[at + 1]);
    return true;
  }
  bool U32(size_t at, uint32_t* v) const {
    if (at + 4 > n_) return false;
    const uint32_t b0 = d_[at], b1 = d_[at + 1], b2 = d_[at + 2],
                   b3 = d_[at + 3];
    *v = little_ ? (b0 | b1 << 8 | b2 << 16 | b3 << 24)
                 : (b0 << 24 | b1 << 16 | b2 << 8 | b3);
    return true;
  }
  // Visits the entries of the IFD at `offset`: f(tag, type, count, value
  // field position).
  template <typename F>
  bool ForEachEntry(uint32_t offset, F&& f) const {
    uint16_t count = 0;
    if (!U16(offset, &count) || count > 1000) return false;
    for (uint16_t i = 0; i < count; ++i) {
      const size_t e = offset + 2 + 12 * static_cast<size_t>(i);
      uint16_t tag = 0, type = 0;
      uint32_t n = 0;
      if (!U16(e, &tag) || !U16(e + 2, &type) || !U32(e + 4, &n)) return false;
      f(tag, type, n, e + 8);
    }
    return true;
  }
  // A SHORT or LONG value stored in the entry.
  bool Integer(uint16_t type, size_t field, uint32_t* v) const {
    if (type == 3) {
      uint16_t s = 0;
      if (!U16(field, &s)) return false;
      *v = s;
      return true;
    }
    if (type == 4) return U32(field, v);
    return false;
  }
  // A RATIONAL stored at the offset in the entry's value field.
  bool Rational(uint16_t type, size_t field, double* v) const {
    uint32_t offset = 0, num = 0, den = 0;
    if (type != 5 || !U32(field, &offset) || !U32(offset, &num) ||
        !U32(offset + 4, &den) || den == 0)
      return false;
    *v = static_cast<double>(num) / den;
    return true;
  }

 private:
  const uint8_t* d_;
  size_t n_;
  bool little_ = true;
};

}  // namespace

std::optional<ExifFocal> ParseJpegExif(const std::string& bytes) {
  const auto* d = reinterpret_cast<const uint8_t*>(bytes.data());
  const size_t n = bytes.size();
  if (n < 4 || d[0] != 0xFF || d[1] != 0xD8) return std::nullopt;
  size_t pos = 2;
  while (pos + 4 <= n && d[pos] == 0xFF) {
    const uint8_t marker = d[pos + 1];
    if (marker == 0xDA || marker == 0xD9)
      break;  // Image data: no more headers.
    const size_t len = static_cast<size_t>(d[pos + 2]) << 8 | d[pos + 3];
    if (len < 2 || pos + 2 + len > n) return std::nullopt;
    if (marker == 0xE1 && len >= 8 &&
        std::memcmp(d + pos + 4, "Exif\0\0", 6) == 0) {
      Tiff tiff(bytes.data() + pos + 10, len - 8);
      if (!tiff.Init()) return std::nullopt;
      uint32_t ifd0 = 0;
      if (!tiff.U32(4, &ifd0)) return std::nullopt;
      uint32_t exif_ifd = 0;
      if (!tiff.ForEachEntry(
              ifd0, [&](uint16_t tag, uint16_t type, uint32_t, size_t field) {
                if (tag == 0x8769) tiff.Integer(type, field, &exif_ifd);
              }))
        return std::nullopt;
      ExifFocal focal;
      if (exif_ifd != 0) {
        tiff.ForEachEntry(
            exif_ifd, [&](uint16_t tag, uint16_t type, uint32_t, size_t field) {
              double r = 0;
              uint32_t i = 0;
              if (tag == 0x920A && tiff.Rational(type, field, &r) && r > 0)
                focal.focal_length_mm = r;
              if (tag == 0xA405 && tiff.Integer(type, field, &i) && i > 0)
                focal.focal_length_35mm = i;
              if (tag == 0xA20E && tiff.Rational(type, field, &r) && r > 0)
                focal.focal_plane_x_res = r;
              if (tag == 0xA210 && tiff.Integer(type, field, &i))
                focal.focal_plane_unit = static_cast<int>(i);
              if (tag == 0xA002 && tiff.Integer(type, field, &i) && i > 0)
                focal.pixel_x_dimension = static_cast<int>(i);
            });
      }
      return focal;
    }
    pos += 2 + len;
  }
  return std::nullopt;
}

std::optional<double> ExifFocalLengthPx(const ExifFocal& exif, int width,
                                        int height) {
  const int longer = std::max(width, height);
  if (exif.focal_length_35mm) return *exif.focal_length_35mm / 36.0 * longer;
  if (exif.focal_length_mm && exif.focal_plane_x_res) {
    const double unit_mm = exif.focal_plane_unit == 3   ? 10.0
                           : exif.focal_plane_unit == 4 ? 1.0
                                                        : 25.4;
    double f = *exif.focal_length_mm * *exif.focal_plane_x_res / unit_mm;
    // The resolution refers to the original width; the file may be smaller.
    if (exif.pixel_x_dimension && *exif.pixel_x_dimension > 0) {
      f *= static_cast<double>(width) / *exif.pixel_x_dimension;
    }
    return f;
  }
  return std::nullopt;
}

std::optional<double> ReadExifFocalLengthPx(const std::string& path, int width,
                                            int height) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  // EXIF sits in the first 64 KiB.
  std::string head(65536, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(in.gcount()));
  const std::optional<ExifFocal> exif = ParseJpegExif(head);
  if (!exif) return std::nullopt;
  const std::optional<double> f = ExifFocalLengthPx(*exif, width, height);
  // Implausible values (field of view beyond ~170 or below ~1 degree) are
  // ignored.
  if (f && (*f < 0.05 * std::max(width, height) ||
            *f > 60.0 * std::max(width, height))) {
    return std::nullopt;
  }
  return f;
}

}  // namespace scm
