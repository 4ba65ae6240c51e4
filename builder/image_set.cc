#include "builder/image_set.h"

#include <filesystem>
#include <stdexcept>

#include <opencv2/core.hpp>

#include "common/file_util.h"
#include "common/image_io.h"

namespace scm {

void ImageSetOptions::Check() const {
  if (images_dir.empty()) {
    throw std::invalid_argument("image set: images_dir is empty");
  }
  if (max_images < 1) {
    throw std::invalid_argument("image set: max_images must be >= 1");
  }
}

ImageSet LoadImageSet(const ImageSetOptions& options) {
  options.Check();
  namespace fs = std::filesystem;
  ImageSet set;
  const std::vector<std::string> files =
      ListImageFiles(options.images_dir, &set.skipped);
  if (static_cast<int>(files.size()) > options.max_images) {
    throw std::runtime_error(
        options.images_dir + ": " + std::to_string(files.size()) +
        " images exceed the limit of " + std::to_string(options.max_images));
  }
  if (!options.masks_dir.empty() && !fs::is_directory(options.masks_dir)) {
    throw std::runtime_error(options.masks_dir +
                             ": masks folder does not exist");
  }
  for (const std::string& path : files) {
    ImageEntry entry;
    entry.path = path;
    entry.name = fs::path(path).filename().string();
    cv::Mat image;
    try {
      image = ReadImageGray(path);
    } catch (const std::runtime_error& e) {
      set.unreadable.push_back(e.what());
      continue;
    }
    entry.width = image.cols;
    entry.height = image.rows;
    if (!options.masks_dir.empty()) {
      const std::string mask =
          (fs::path(options.masks_dir) / (entry.name + ".png")).string();
      if (FileExists(mask)) {
        const cv::Mat m = ReadImageGray(mask);
        if (m.size() != image.size()) {
          throw std::runtime_error(
              mask + ": mask is " + std::to_string(m.cols) + "x" +
              std::to_string(m.rows) + " but its image is " +
              std::to_string(image.cols) + "x" + std::to_string(image.rows));
        }
        entry.mask_path = mask;
      } else {
        set.missing_masks.push_back(entry.name);
      }
    }
    set.images.push_back(entry);
  }
  return set;
}

}  // namespace scm
