#include "common/model.h"

#include <filesystem>
#include <stdexcept>
#include <string_view>
#include <utility>
#include <vector>

#include "common/file_util.h"
#include "common/model_sections.h"

namespace scm {

std::string DescriptorKindName(DescriptorKind kind) {
  return kind == DescriptorKind::kRootSiftU8 ? "rootsift_u8" : "colmap_sift_u8";
}

void ObjectModel::Check(bool check_decoding) const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("model: " + what);
  };
  if (stats.size() != points.size()) fail("stats and points differ in count");
  surface.Check();
  if (static_cast<size_t>(descriptors.rows()) != views.size())
    fail("descriptors and views differ in count");
  for (const ModelView& v : views) {
    if (v.point_index >= points.size()) fail("view refers to a missing point");
    if (v.camera_index >= cameras.size())
      fail("view refers to a missing camera");
  }
  for (const auto& p : points) {
    if (!p.allFinite()) fail("non-finite point");
  }
  if (name.size() > 4096) fail("name too long");
  feature_options.Check();
  if (!quantizer.empty()) {
    try {
      quantizer.Check();
    } catch (const std::invalid_argument& e) {
      fail(e.what());
    }
    if (descriptor_codes.size() != views.size() * quantizer.subspaces)
      fail("descriptor codes and views differ in count");
    if (check_decoding && DecodeDescriptors(quantizer, descriptor_codes.data(),
                                            views.size()) != descriptors)
      fail("descriptors differ from the decoding of their codes");
  } else if (!descriptor_codes.empty()) {
    fail("descriptor codes without a quantizer");
  }
}

void QuantizeDescriptors(ObjectModel* model,
                         const ProductQuantizerOptions& options) {
  model->quantizer = TrainProductQuantizer(model->descriptors, options);
  model->descriptor_codes =
      EncodeDescriptors(model->quantizer, model->descriptors);
  model->descriptors =
      DecodeDescriptors(model->quantizer, model->descriptor_codes.data(),
                        static_cast<size_t>(model->descriptors.rows()));
}

std::string DescriptorCodeName(const ObjectModel& model) {
  if (model.quantizer.empty()) return "u8";
  return (model.quantizer.rotated() ? "opq" : "pq") +
         std::to_string(model.quantizer.subspaces);
}

std::string SerializeModel(const ObjectModel& model) {
  using namespace model_sections;
  CheckWritable(model);
  std::vector<Section> sections;
  sections.push_back({"HEAD", EncodeHead(model)});
  sections.push_back({"PNTS", EncodePoints(model)});
  sections.push_back({"STAT", EncodeStats(model)});
  for (Section& s : EncodeDescriptorSections(model))
    sections.push_back(std::move(s));
  sections.push_back({"VIEW", EncodeViews(model)});
  sections.push_back({"CAMS", EncodeCameras(model)});
  if (!model.surface.empty())
    sections.push_back({"SURF", EncodeSurfaceCloud(model.surface)});
  return AssembleFile(sections, model.name);
}

void WriteModel(const std::string& path, const ObjectModel& model) {
  WriteFileAtomic(path, SerializeModel(model));
}

namespace {

// ParseModel's stages in the order docs/model_format.md gives (Validation):
// every size is checked against the header's counts before anything is
// allocated, and the payloads are decoded after.
ObjectModel ParseSections(std::string_view bytes) {
  using namespace model_sections;
  const uint32_t version = ReadFixedHeader(bytes);
  const SectionTable table(bytes);
  ObjectModel model;
  model.format_version = version;
  const HeadCounts counts = ParseHead(table.Payload("HEAD"), &model);
  if (version < 2 && counts.descriptor_code != "u8")
    throw FormatError("descriptor code '" + counts.descriptor_code +
                      "' in a version 1 file");

  const std::string_view pnts = table.Payload("PNTS");
  const std::string_view stat = table.Payload("STAT");
  const std::string_view view = table.Payload("VIEW");
  const size_t num_points = counts.num_points, num_views = counts.num_views;
  const RecordLayout layout = LayoutOfVersion(version);
  CheckPointRecordSizes(pnts, stat, layout, num_points);
  const DescriptorPayloads descriptors =
      ReadDescriptorShape(table, version, counts, &model.quantizer);
  CheckViewRecordSize(view, layout, num_views);

  DecodePointsAndStats(pnts, stat, layout, num_points, &model);
  DecodeDescriptorPayloads(descriptors, num_views, &model);
  model.cameras = DecodeCameras(table.Payload("CAMS"), counts.num_cameras);
  if (table.Has("SURF")) {
    try {
      model.surface = DecodeSurfaceCloud(table.Payload("SURF"));
    } catch (const std::runtime_error& e) {
      throw FormatError(e.what());
    }
  }
  model.views = layout.implicit_views
                    ? DecodeImplicitViews(view, stat, layout, num_views,
                                          model.points, model.cameras)
                    : DecodeExplicitViews(view, layout, num_views);
  try {
    model.Check(/*check_decoding=*/false);  // The decoding is the codes'.
  } catch (const std::invalid_argument& e) {
    throw FormatError(std::string("inconsistent model: ") + e.what());
  }
  return model;
}

}  // namespace

ObjectModel ParseModel(const std::string& bytes, const std::string& name) {
  try {
    return ParseSections(bytes);
  } catch (const model_sections::FormatError& e) {
    throw std::runtime_error(name + ": " + e.what());
  }
}

ObjectModel ReadModel(const std::string& path) {
  if (!FileExists(path))
    throw std::runtime_error(path + ": model file not found");
  std::error_code ec;
  const uint64_t size = std::filesystem::file_size(path, ec);
  if (ec) throw std::runtime_error(path + ": cannot read: " + ec.message());
  if (size > kMaxModelBytes) {
    throw std::runtime_error(path + ": " + std::to_string(size) +
                             " bytes exceed the model size limit of " +
                             std::to_string(kMaxModelBytes >> 20) + " MiB");
  }
  return ParseModel(ReadFileBytes(path), path);
}

}  // namespace scm
