// scm-info: header, counts and camera table of a SIFT-Cloud-Model file.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/catalog.h"
#include "common/cli.h"
#include "common/file_util.h"
#include "common/model.h"
#include "common/model_picture.h"

namespace {

nlohmann::json ModelJson(const scm::ObjectModel& m, const std::string& path) {
  nlohmann::json j;
  j["file"] = path;
  j["format_version"] = m.format_version;
  j["name"] = m.name;
  j["units"] = m.units;
  j["scale_source"] = m.scale_source;
  j["descriptor_kind"] = scm::DescriptorKindName(m.descriptor_kind);
  j["descriptor_code"] = scm::DescriptorCodeName(m);
  j["feature_options"] = scm::FeatureOptionsToJson(m.feature_options);
  j["bbox_min"] = {m.bbox_min.x(), m.bbox_min.y(), m.bbox_min.z()};
  j["bbox_max"] = {m.bbox_max.x(), m.bbox_max.y(), m.bbox_max.z()};
  j["source"] = m.source;
  j["num_points"] = m.points.size();
  j["num_descriptors"] = m.views.size();
  j["num_cameras"] = m.cameras.size();
  nlohmann::json cams = nlohmann::json::array();
  for (const auto& c : m.cameras) {
    const Eigen::Matrix3d r = c.cam_from_object.RotationMatrix();
    const Eigen::Vector3d& t = c.cam_from_object.translation;
    cams.push_back({{"name", c.name},
                    {"cam_from_object",
                     {{"R",
                       {r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2),
                        r(2, 0), r(2, 1), r(2, 2)}},
                      {"t", {t.x(), t.y(), t.z()}}}},
                    {"width", c.intrinsics.width},
                    {"height", c.intrinsics.height},
                    {"fx", c.intrinsics.fx},
                    {"fy", c.intrinsics.fy},
                    {"cx", c.intrinsics.cx},
                    {"cy", c.intrinsics.cy},
                    {"distortion", c.intrinsics.distortion}});
  }
  j["cameras"] = cams;
  return j;
}

// --catalog: every model read (checksums checked) and compared with the
// first's feature options, as the detector will; a table on standard
// output. Exit code 1 when a model is missing, unreadable or incompatible.
int CheckCatalog(const std::string& path) {
  const scm::Catalog catalog = scm::ReadCatalog(path);
  std::printf(
      "| object | id | model | state | points | descriptors | cameras | bytes "
      "|\n|---|---|---|---|---|---|---|---|\n");
  int bad = 0;
  std::optional<scm::FeatureOptions> first;
  int64_t descriptors = 0;
  for (const scm::CatalogEntry& e : catalog.objects) {
    const std::string id = e.id > 0 ? std::to_string(e.id) : "-";
    try {
      const scm::ObjectModel m = scm::ReadModel(e.model);
      scm::FeatureOptions same = m.feature_options;
      std::string state = "ok";
      if (first) {
        same.contrast_threshold = first->contrast_threshold;
        if (same != *first) state = "feature options differ from the first's";
      } else {
        first = m.feature_options;
      }
      bad += state != "ok";
      descriptors += m.descriptors.rows();
      std::error_code ec;
      std::printf(
          "| %s | %s | %s | %s | %zu | %zu | %zu | %lld |\n",
          scm::Printable(e.name).c_str(), id.c_str(),
          scm::Printable(e.model).c_str(), state.c_str(), m.points.size(),
          m.views.size(), m.cameras.size(),
          static_cast<long long>(std::filesystem::file_size(e.model, ec)));
    } catch (const std::exception& err) {
      ++bad;
      std::printf("| %s | %s | %s | %s | | | | |\n",
                  scm::Printable(e.name).c_str(), id.c_str(),
                  scm::Printable(e.model).c_str(),
                  scm::Printable(err.what()).c_str());
    }
  }
  std::printf("\n%zu objects, %lld descriptors, %d with a problem\n",
              catalog.objects.size(), static_cast<long long>(descriptors), bad);
  return bad > 0 ? 1 : 0;
}

}  // namespace

int RunInfo(int argc, char** argv) {
  CLI::App app{
      "scm-info: print a SIFT-Cloud-Model's header, counts and camera table"};
  std::string path;
  bool json = false;
  std::string catalog;
  auto* model = app.add_option("model", path, "Model file (.scm)");
  auto* json_flag = app.add_flag("--json", json, "Print JSON instead of text");
  app.add_option("--catalog", catalog,
                 "Instead of a model: check a catalog (manifest or folder of "
                 "models): every model present, readable (checksums) and "
                 "loadable together; a table of them")
      ->check(CLI::ExistingPath)
      ->excludes(model)
      ->excludes(json_flag);
  std::string picture;
  app.add_option("--picture", picture,
                 "Also draw the model into this PNG: its points (coloured by "
                 "how many photos saw each) and training cameras from above, "
                 "the front and a three-quarter view")
      ->needs(model)
      ->excludes(json_flag);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (path.empty() && catalog.empty()) {
    std::cerr << "scm-info: error: give a model file or --catalog\n";
    return 2;
  }
  if (!picture.empty()) {
    if (scm::SameFile(picture, path)) {
      std::cerr << "scm-info: error: --picture " << scm::Printable(picture)
                << " is the model file itself\n";
      return 2;
    }
    const std::string ext = std::filesystem::path(picture).extension().string();
    if (ext != ".png" && ext != ".PNG") {
      std::cerr << "scm-info: error: --picture " << scm::Printable(picture)
                << ": the picture is a PNG (name it .png)\n";
      return 2;
    }
  }
  try {
    if (!catalog.empty()) return CheckCatalog(catalog);
    const scm::ObjectModel m = scm::ReadModel(path);
    if (!picture.empty()) {
      std::vector<uchar> png;
      cv::imencode(".png", scm::DrawModelPicture(m), png);
      scm::WriteFileAtomic(
          picture, std::string_view(reinterpret_cast<const char*>(png.data()),
                                    png.size()));
      std::cerr << "scm-info: drew " << scm::Printable(picture) << "\n";
    }
    if (json) {
      std::cout << ModelJson(m, path).dump(2) << "\n";
      return 0;
    }
    std::printf("%s: siftcloud model, format %u\n", path.c_str(),
                m.format_version);
    std::printf("  name:         %s\n", scm::Printable(m.name).c_str());
    std::printf("  units:        %s (%s)\n", scm::Printable(m.units).c_str(),
                scm::Printable(m.scale_source).c_str());
    std::printf(
        "  descriptors:  %s, %s\n",
        scm::DescriptorKindName(m.descriptor_kind).c_str(),
        m.quantizer.empty()
            ? "128 bytes each (u8)"
            : (scm::DescriptorCodeName(m) + ": " +
               std::to_string(m.quantizer.subspaces) +
               " bytes each, product-quantized with " +
               std::to_string(m.quantizer.centroids) +
               " centroids per subspace" +
               (m.quantizer.rotated() ? ", after a rotation onto " +
                                            std::to_string(m.quantizer.dims) +
                                            " principal components"
                                      : std::string()))
                  .c_str());
    std::printf(
        "  points:       %zu\n  descriptors:  %zu\n  cameras:      %zu\n",
        m.points.size(), m.views.size(), m.cameras.size());
    std::printf("  bounding box: [%.4g %.4g %.4g] .. [%.4g %.4g %.4g]\n",
                m.bbox_min.x(), m.bbox_min.y(), m.bbox_min.z(), m.bbox_max.x(),
                m.bbox_max.y(), m.bbox_max.z());
    std::printf("  features:     %s\n",
                scm::FeatureOptionsToJson(m.feature_options).dump().c_str());
    std::printf("  source:       %s\n",
                scm::Printable(m.source.dump()).c_str());
    std::printf("  cameras (name, camera centre in object frame, fx):\n");
    for (const auto& c : m.cameras) {
      const Eigen::Vector3d centre = c.cam_from_object.SourceCentreOfTarget();
      std::printf("    %-24s % .4g % .4g % .4g  fx %.1f\n",
                  scm::Printable(c.name).c_str(), centre.x(), centre.y(),
                  centre.z(), c.intrinsics.fx);
    }
  } catch (const std::exception& e) {
    std::cerr << "scm-info: error: " << scm::Printable(e.what()) << "\n";
    return 1;
  }
  return 0;
}

int main(int argc, char** argv) {
  return scm::RunTool("scm-info", RunInfo, argc, argv);
}
