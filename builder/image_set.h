#pragma once

#include <string>
#include <vector>

namespace scm {

struct ImageSetOptions {
  std::string images_dir;  // Folder of training photos.
  std::string masks_dir;   // Optional: <masks_dir>/<image name>.png, 0 =
                           // ignore (COLMAP's convention).
  int max_images = 5000;   // A build refuses larger sets (resource limit).

  void Check() const;
};

struct ImageEntry {
  std::string name;       // File name inside images_dir.
  std::string path;       // Full path.
  int width = 0;          // Pixels.
  int height = 0;         // Pixels.
  std::string mask_path;  // Empty when there is no mask for this image.
};

struct ImageSet {
  std::vector<ImageEntry> images;          // Readable images, sorted by name.
  std::vector<std::string> skipped;        // Files that are not images.
  std::vector<std::string> unreadable;     // "path: reason" for bad images.
  std::vector<std::string> missing_masks;  // Images without a mask file.
};

// Scans the training folder: every image is decoded once to check it and
// read its size; unreadable ones are listed and skipped, non-images are
// listed. A mask whose size differs from its image is an error. Throws
// std::runtime_error naming the folder or file: missing folder, too many
// images, bad mask.
ImageSet LoadImageSet(const ImageSetOptions& options);

}  // namespace scm
