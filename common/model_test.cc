#include "common/model.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>

#include <gtest/gtest.h>

#include "common/crc32.h"
#include "common/file_util.h"
#include "common/model_sections.h"
#include "tests/legacy_model.h"
#include "tests/test_util.h"

namespace scm {
namespace {

ObjectModel SampleModel() {
  ObjectModel m;
  m.name = "mug";
  m.units = "mm";
  m.scale_source = "known-distance";
  m.feature_options.max_num_features = 3000;
  m.bbox_min = {-1, -2, 0};
  m.bbox_max = {1, 2, 3};
  m.source = {{"images", 36}, {"colmap_version", "3.8"}};
  std::uniform_real_distribution<float> u(-1, 1);
  auto& rng = test::TestRng();
  for (int i = 0; i < 50; ++i) {
    m.points.emplace_back(u(rng), u(rng), u(rng));
    PointStats s;
    s.track_length = 3 + i % 5;
    s.reproj_error_px = 0.25f * (i % 4);
    s.rgb = {static_cast<uint8_t>(i), 20, 200};
    m.stats.push_back(s);
  }
  for (int c = 0; c < 3; ++c) {
    ModelCamera cam;
    cam.name = "img_" + std::to_string(c) + ".png";
    cam.cam_from_object = Rigid3d(AngleAxisDeg(10.0 * c, {0, 0, 1}),
                                  Eigen::Vector3d(0, 0, 5 + c));
    cam.intrinsics = CameraIntrinsics::Pinhole(640, 480, 600);
    cam.intrinsics.distortion[0] = -0.1 * c;
    m.cameras.push_back(cam);
  }
  // 70 views grouped by point, as the builder writes them: points 0..19
  // have two, the others one; each looks at its camera's centre.
  m.descriptors.resize(70, 128);
  for (int p = 0; p < 50; ++p) {
    for (int r = 0; r < (p < 20 ? 2 : 1); ++r) {
      ModelView v;
      v.point_index = p;
      v.camera_index = (p + r) % 3;
      v.direction =
          (m.cameras[v.camera_index].cam_from_object.SourceCentreOfTarget() -
           m.points[p].cast<double>())
              .normalized()
              .cast<float>();
      const int i = static_cast<int>(m.views.size());
      for (int k = 0; k < 128; ++k)
        m.descriptors(i, k) = static_cast<uint8_t>((i * 7 + k) % 256);
      m.views.push_back(v);
    }
  }
  return m;
}

TEST(Crc32, KnownValue) {
  // The standard check value of CRC-32/ISO-HDLC.
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(Crc32("6789", 4, Crc32("12345", 5)), 0xCBF43926u);
}

TEST(Model, RoundTrip) {
  test::TempDir dir;
  const ObjectModel m = SampleModel();
  WriteModel(dir.File("m.scm"), m);
  const ObjectModel r = ReadModel(dir.File("m.scm"));
  EXPECT_EQ(r.format_version, kModelFormatVersion);
  EXPECT_EQ(r.name, "mug");
  EXPECT_EQ(r.units, "mm");
  EXPECT_EQ(r.scale_source, "known-distance");
  EXPECT_EQ(r.feature_options, m.feature_options);
  EXPECT_EQ(r.descriptor_kind, DescriptorKind::kRootSiftU8);
  EXPECT_EQ(r.source["images"], 36);
  ASSERT_EQ(r.points.size(), 50u);
  for (size_t i = 0; i < 50; ++i) {
    EXPECT_EQ(r.points[i], m.points[i]);
    EXPECT_EQ(r.stats[i].track_length, m.stats[i].track_length);
    EXPECT_EQ(r.stats[i].reproj_error_px, m.stats[i].reproj_error_px);
    EXPECT_EQ(r.stats[i].rgb, m.stats[i].rgb);
  }
  EXPECT_TRUE(r.descriptors == m.descriptors);
  ASSERT_EQ(r.views.size(), 70u);
  double worst_deg = 0;
  for (size_t i = 0; i < 70; ++i) {
    EXPECT_EQ(r.views[i].point_index, m.views[i].point_index);
    EXPECT_EQ(r.views[i].camera_index, m.views[i].camera_index);
    EXPECT_NEAR(r.views[i].direction.norm(), 1.0, 1e-6);
    const Eigen::Vector3d a = r.views[i].direction.cast<double>(),
                          b = m.views[i].direction.cast<double>();
    worst_deg = std::max(worst_deg,
                         std::atan2(a.cross(b).norm(), a.dot(b)) * 180 / M_PI);
  }
  // Format 3 derives the directions from the cameras.
  EXPECT_LT(worst_deg, 1e-4);
  ASSERT_EQ(r.cameras.size(), 3u);
  EXPECT_EQ(r.cameras[2].name, "img_2.png");
  EXPECT_THAT(r.cameras[2].cam_from_object,
              test::PoseNear(m.cameras[2].cam_from_object, 1e-9, 1e-12));
  EXPECT_EQ(r.cameras[2].intrinsics.distortion[0],
            m.cameras[2].intrinsics.distortion[0]);
  EXPECT_EQ(r.bbox_max, m.bbox_max);
  // Serialization is deterministic, and reading does not move a rounded
  // value: a model read back is written to the same bytes.
  EXPECT_EQ(SerializeModel(m), SerializeModel(r));
}

// The library writes only the current version; files of the older ones
// come from the test fixture (tests/legacy_model.h).
TEST(Model, Version1StillRead) {
  const ObjectModel m = SampleModel();
  const std::string v1 = test::SerializeLegacyModel(m, 1);
  uint32_t version;
  std::memcpy(&version, &v1[8], 4);
  EXPECT_EQ(version, 1u);
  const ObjectModel r = ParseModel(v1, "v1.scm");
  EXPECT_EQ(r.format_version, 1u);
  for (size_t i = 0; i < 70; ++i)  // Format 1 keeps the floats as they are.
    EXPECT_EQ(r.views[i].direction, m.views[i].direction);
  EXPECT_TRUE(r.descriptors == m.descriptors);
  EXPECT_EQ(test::SerializeLegacyModel(r, 1), v1);
  // Read back, it is written in the current format like any model.
  EXPECT_EQ(SerializeModel(r), SerializeModel(m));
  // Format 3 and later store 18 bytes fewer per view and 4 per point (the
  // sections' padding to 8 bytes differs).
  EXPECT_NEAR(static_cast<double>(v1.size() - SerializeModel(m).size()),
              70 * 18 + 50 * 4, 16);
}

// The writer (which stores a view as its camera alone) refuses `m` with a
// message containing `fragment`.
void ExpectWriterRefuses(const ObjectModel& m, const std::string& fragment) {
  try {
    SerializeModel(m);
    ADD_FAILURE() << "wrote a model the format cannot store (" << fragment
                  << ")";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos)
        << e.what();
  }
}

TEST(Model, Version2StillRead) {
  ObjectModel m = SampleModel();
  // Format 2 stores the direction itself (octahedral), so it holds one
  // that does not point at the camera.
  m.views[5].direction = Eigen::Vector3f(0.6f, 0, -0.8f);
  const std::string v2 = test::SerializeLegacyModel(m, 2);
  const ObjectModel r = ParseModel(v2, "v2.scm");
  EXPECT_EQ(r.format_version, 2u);
  ASSERT_EQ(r.views.size(), m.views.size());
  double worst_deg = 0;
  for (size_t i = 0; i < r.views.size(); ++i) {
    EXPECT_EQ(r.views[i].point_index, m.views[i].point_index);
    EXPECT_EQ(r.views[i].camera_index, m.views[i].camera_index);
    const Eigen::Vector3d a = r.views[i].direction.cast<double>(),
                          b = m.views[i].direction.cast<double>();
    worst_deg = std::max(worst_deg,
                         std::atan2(a.cross(b).norm(), a.dot(b)) * 180 / M_PI);
  }
  EXPECT_LT(worst_deg, 0.005);  // Octahedral int16 directions.
  EXPECT_EQ(test::SerializeLegacyModel(r, 2), v2);
  // The current format cannot store that direction, and says so.
  ExpectWriterRefuses(m, "direction to its camera");
}

TEST(Model, Version3StillRead) {
  const ObjectModel m = SampleModel();
  const std::string v3 = test::SerializeLegacyModel(m, 3);
  const ObjectModel r = ParseModel(v3, "v3.scm");
  EXPECT_EQ(r.format_version, 3u);
  // Version 4 only added the rotated quantizer: the same model reads the
  // same from both.
  const ObjectModel r4 = ParseModel(SerializeModel(m), "v4.scm");
  ASSERT_EQ(r.views.size(), r4.views.size());
  for (size_t i = 0; i < r.views.size(); ++i) {
    EXPECT_EQ(r.views[i].point_index, r4.views[i].point_index);
    EXPECT_EQ(r.views[i].camera_index, r4.views[i].camera_index);
    EXPECT_EQ(r.views[i].direction, r4.views[i].direction);
  }
  EXPECT_EQ(SerializeModel(r), SerializeModel(r4));
}

TEST(Model, WriterNeedsViewsGroupedByPoint) {
  ObjectModel m = SampleModel();
  std::swap(m.views[0], m.views[40]);  // Point 0's view after point 20's.
  // Format 2 stored each view's point; the current format cannot.
  const ObjectModel r = ParseModel(test::SerializeLegacyModel(m, 2), "v2.scm");
  EXPECT_EQ(r.views[0].point_index, m.views[0].point_index);
  ExpectWriterRefuses(m, "grouped by point");
}

void ExpectRejected(const std::string& bytes, const std::string& fragment) {
  try {
    ParseModel(bytes, "x.scm");
    ADD_FAILURE() << "accepted a bad model (" << fragment << ")";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("x.scm: ", 0), 0u) << msg;
    if (!fragment.empty()) {
      EXPECT_NE(msg.find(fragment), std::string::npos) << msg;
    }
  }
}

TEST(Model, RejectsTruncation) {
  const std::string good = SerializeModel(SampleModel());
  // Every length short of the whole file is rejected, including each
  // section boundary.
  for (size_t n = 0; n < good.size(); n += (n < 400 ? 1 : 37)) {
    ExpectRejected(good.substr(0, n), "");
  }
  ExpectRejected(good.substr(0, good.size() - 1), "truncated");
}

TEST(Model, RejectsFlippedBytes) {
  const std::string good = SerializeModel(SampleModel());
  std::uniform_int_distribution<size_t> pos(16, good.size() - 1);
  int rejected = 0, tried = 0;
  for (int i = 0; i < 300; ++i) {
    std::string bad = good;
    const size_t p = pos(test::TestRng());
    bad[p] = static_cast<char>(bad[p] ^ 0x5A);
    // Padding between sections carries no data; a flip there is harmless.
    ++tried;
    try {
      ParseModel(bad, "x.scm");
    } catch (const std::runtime_error&) {
      ++rejected;
      continue;
    }
    // Accepted: then the flipped byte must have been padding.
    EXPECT_EQ(good[p], '\0') << "flip at " << p << " accepted";
  }
  EXPECT_GT(rejected, tried * 9 / 10);
}

TEST(Model, RejectsWrongMagicAndNewerVersion) {
  std::string bytes = SerializeModel(SampleModel());
  std::string wrong = bytes;
  wrong[1] = 'X';
  ExpectRejected(wrong, "wrong magic");
  ExpectRejected("PK\x03\x04 a zip file, not a model at all", "wrong magic");
  std::string newer = bytes;
  const uint32_t v = kModelFormatVersion + 1;
  std::memcpy(&newer[8], &v, 4);
  ExpectRejected(newer, "newer");
  std::string bad_table = bytes;
  bad_table[20] ^= 1;
  ExpectRejected(bad_table, "checksum");
}

ObjectModel QuantizedSampleModel(int subspaces = 32) {
  ObjectModel m = SampleModel();
  ProductQuantizerOptions options;
  options.subspaces = subspaces;
  options.centroids = 16;  // Fewer than the 70 rows: codes are lossy.
  QuantizeDescriptors(&m, options);
  return m;
}

// Replaces a section's payload bytes in place (same size) through `patch`
// and recomputes its checksum and the table's, so that only the semantic
// checks can reject the result. Offsets of the fixed header may be patched
// with tag "".
std::string PatchSection(std::string bytes, const std::string& tag,
                         const std::function<void(char*, size_t)>& patch) {
  uint32_t count;
  std::memcpy(&count, &bytes[12], 4);
  for (uint32_t i = 0; i < count; ++i) {
    char* entry = &bytes[16 + 24 * i];
    if (tag.empty() || std::string(entry, 4) != tag) continue;
    uint64_t offset, size;
    std::memcpy(&offset, entry + 8, 8);
    std::memcpy(&size, entry + 16, 8);
    patch(&bytes[offset], size);
    const uint32_t crc = Crc32(&bytes[offset], size);
    std::memcpy(entry + 4, &crc, 4);
  }
  if (tag.empty()) patch(&bytes[0], 16);
  const size_t table_end = 16 + 24 * count;
  const uint32_t table_crc = Crc32(bytes.data(), table_end);
  std::memcpy(&bytes[table_end], &table_crc, 4);
  return bytes;
}

// A patch writing `value` as a uint32 at `offset`.
std::function<void(char*, size_t)> SetU32(size_t offset, uint32_t value) {
  return [=](char* p, size_t) { std::memcpy(p + offset, &value, 4); };
}

TEST(Model, QuantizedRoundTrip) {
  const ObjectModel u8 = SampleModel();
  const ObjectModel m = QuantizedSampleModel();
  EXPECT_EQ(DescriptorCodeName(u8), "u8");
  EXPECT_EQ(DescriptorCodeName(m), "pq32");
  ASSERT_EQ(m.descriptor_codes.size(), 70u * 32);
  EXPECT_FALSE(m.descriptors == u8.descriptors);  // 16 centroids: lossy.
  const std::string bytes = SerializeModel(m);
  // The codes are a quarter of the descriptors' bytes.
  const double saved = static_cast<double>(SerializeModel(u8).size()) -
                       static_cast<double>(bytes.size());
  EXPECT_NEAR(saved, 70 * 96 - 16 * 128 - 8, 80);  // Less header, padding.
  const ObjectModel r = ParseModel(bytes, "x.scm");
  EXPECT_EQ(r.format_version, kModelFormatVersion);
  EXPECT_EQ(r.quantizer.subspaces, 32);
  EXPECT_EQ(r.quantizer.centroids, 16);
  EXPECT_EQ(r.quantizer.codebook, m.quantizer.codebook);
  EXPECT_EQ(r.descriptor_codes, m.descriptor_codes);
  EXPECT_TRUE(r.descriptors == m.descriptors);
  EXPECT_EQ(SerializeModel(r), bytes);
  // Versions 2 and 3 stored the same codes.
  for (uint32_t version : {2u, 3u}) {
    const ObjectModel old =
        ParseModel(test::SerializeLegacyModel(m, version), "old.scm");
    EXPECT_EQ(old.format_version, version);
    EXPECT_EQ(old.descriptor_codes, m.descriptor_codes);
    EXPECT_TRUE(old.descriptors == m.descriptors);
  }
}

TEST(Model, QuantizedRejectsTruncationAndFlips) {
  const std::string good = SerializeModel(QuantizedSampleModel(16));
  for (size_t n = 0; n < good.size(); n += (n < 400 ? 1 : 13))
    ExpectRejected(good.substr(0, n), "");
  std::uniform_int_distribution<size_t> pos(16, good.size() - 1);
  for (int i = 0; i < 300; ++i) {
    std::string bad = good;
    const size_t p = pos(test::TestRng());
    bad[p] = static_cast<char>(bad[p] ^ 0x21);
    try {
      ParseModel(bad, "x.scm");
    } catch (const std::runtime_error&) {
      continue;
    }
    EXPECT_EQ(good[p], '\0') << "flip at " << p << " accepted";
  }
}

TEST(Model, QuantizedRejectsInconsistentCodes) {
  const std::string good = SerializeModel(QuantizedSampleModel());
  // An empty patch leaves a file the reader accepts: the rejections below
  // come from the values, not from the checksums.
  EXPECT_NO_THROW(
      ParseModel(PatchSection(good, "PQCD", [](char*, size_t) {}), "x.scm"));
  ExpectRejected(PatchSection(good, "PQCD", [](char* p, size_t) { p[5] = 16; }),
                 "outside the codebook");
  ExpectRejected(PatchSection(good, "PQCB", SetU32(4, 17)), "PQCB size");
  ExpectRejected(PatchSection(good, "PQCB", SetU32(0, 16)),
                 "does not match the codebook");
  ExpectRejected(PatchSection(good, "", SetU32(8, 1)), "version 1 file");
  // A builder bug that left descriptors and codes apart is refused on write.
  ObjectModel m = QuantizedSampleModel();
  m.descriptors(3, 3) ^= 1;
  EXPECT_THROW(SerializeModel(m), std::invalid_argument);
}

ObjectModel RotatedSampleModel() {
  ObjectModel m = SampleModel();
  ProductQuantizerOptions options;
  options.subspaces = 8;
  options.rotate = true;
  options.centroids = 16;
  QuantizeDescriptors(&m, options);
  return m;
}

// A patch writing `value` as a float32 at `offset`.
std::function<void(char*, size_t)> SetF32(size_t offset, float value) {
  return [=](char* p, size_t) { std::memcpy(p + offset, &value, 4); };
}

TEST(Model, RotatedQuantizerRoundTrip) {
  const ObjectModel m = RotatedSampleModel();
  EXPECT_EQ(DescriptorCodeName(m), "opq8");
  ASSERT_EQ(m.quantizer.dims, 32);
  const std::string bytes = SerializeModel(m);
  const ObjectModel r = ParseModel(bytes, "x.scm");
  EXPECT_EQ(r.format_version, 4u);
  ASSERT_TRUE(r.quantizer.rotated());
  EXPECT_EQ(r.quantizer.dims, 32);
  EXPECT_EQ(r.quantizer.mean, m.quantizer.mean);
  EXPECT_EQ(r.quantizer.basis, m.quantizer.basis);
  EXPECT_EQ(r.quantizer.basis_scale, m.quantizer.basis_scale);
  EXPECT_EQ(r.quantizer.coordinate_scale, m.quantizer.coordinate_scale);
  EXPECT_EQ(r.quantizer.codebook, m.quantizer.codebook);
  EXPECT_EQ(r.descriptor_codes, m.descriptor_codes);
  EXPECT_TRUE(r.descriptors == m.descriptors);
  EXPECT_EQ(SerializeModel(r), bytes);
  // Every truncation is a clean error.
  for (size_t n = 0; n < bytes.size(); n += (n < 400 ? 1 : 11))
    ExpectRejected(bytes.substr(0, n), "");
}

TEST(Model, RotatedQuantizerRejectsBadRotation) {
  const std::string good = SerializeModel(RotatedSampleModel());
  EXPECT_NO_THROW(
      ParseModel(PatchSection(good, "PQRT", [](char*, size_t) {}), "x.scm"));
  // PQRT: uint32 D, float32 mean x 128, basis scales x D, coordinate scales
  // x D, then the int8 basis.
  ExpectRejected(PatchSection(good, "PQRT", SetU32(0, 31)), "PQRT size");
  ExpectRejected(PatchSection(good, "PQRT", SetU32(0, 0)),
                 "0 rotated coordinates");
  ExpectRejected(PatchSection(good, "PQRT", SetF32(4 + 4 * 5, std::nanf(""))),
                 "not finite");
  ExpectRejected(PatchSection(good, "PQRT", SetF32(4 + 512 + 4 * 2, -1.f)),
                 "negative");
  ExpectRejected(PatchSection(good, "PQRT", SetF32(4 + 512 + 4 * 32, 1e30f)),
                 "out of range");
  ExpectRejected(PatchSection(good, "PQCB", SetU32(0, 16)),
                 "does not match the codebook");
  // A version 3 reader knows no rotation: such a file cannot say version 3.
  ExpectRejected(PatchSection(good, "", SetU32(8, 3)), "version 3 file");
}

TEST(Model, Version3RejectsInconsistentViews) {
  const std::string good = SerializeModel(SampleModel());
  EXPECT_NO_THROW(
      ParseModel(PatchSection(good, "STAT", [](char*, size_t) {}), "x.scm"));
  // STAT byte 7 of each record: the point's view count.
  ExpectRejected(PatchSection(good, "STAT", [](char* p, size_t) { ++p[7]; }),
                 "views");
  ExpectRejected(PatchSection(good, "STAT", [](char* p, size_t) { p[7] = 0; }),
                 "views");
  // VIEW: one uint16 camera index per view.
  ExpectRejected(PatchSection(good, "VIEW", [](char* p, size_t) { p[0] = 3; }),
                 "missing camera 3");
  // A point moved onto its camera's centre (camera 0 is at 0, 0, -5) has
  // no direction.
  ExpectRejected(PatchSection(good, "PNTS",
                              [](char* p, size_t) {
                                const float c[3] = {0, 0, -5};
                                std::memcpy(p, c, sizeof(c));
                              }),
                 "camera's centre");
}

TEST(Model, ReadErrorsNameTheFile) {
  test::TempDir dir;
  try {
    ReadModel(dir.File("none.scm"));
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("none.scm"), std::string::npos);
  }
  // Resource limit: a file over kMaxModelBytes is refused before reading
  // (a sparse file: no disk space used).
  const std::string huge = dir.File("huge.scm");
  std::ofstream(huge).close();
  std::filesystem::resize_file(huge, kMaxModelBytes + 1);
  try {
    ReadModel(huge);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("model size limit"), std::string::npos)
        << e.what();
  }
  ObjectModel bad = SampleModel();
  bad.views[0].camera_index = 99;
  EXPECT_THROW(SerializeModel(bad), std::invalid_argument);
}

// The reader's and writer's stages alone (common/model_sections.h).
namespace ms = model_sections;

TEST(ModelSections, FixedHeader) {
  const std::string good = SerializeModel(SampleModel());
  EXPECT_EQ(ms::ReadFixedHeader(good), kModelFormatVersion);
  EXPECT_THROW(ms::ReadFixedHeader(good.substr(0, 15)), ms::FormatError);
  std::string v0 = good;
  std::memset(&v0[8], 0, 4);
  EXPECT_THROW(ms::ReadFixedHeader(v0), ms::FormatError);
}

TEST(ModelSections, SectionTable) {
  const ObjectModel m = SampleModel();
  const std::string good = SerializeModel(m);
  const ms::SectionTable table(good);
  EXPECT_EQ(table.Payload("PNTS"), ms::EncodePoints(m));
  EXPECT_EQ(table.Payload("VIEW"), ms::EncodeViews(m));
  EXPECT_THROW(table.Payload("PQCB"), ms::FormatError);  // Missing.
  std::string cut = good;
  cut.resize(40);
  EXPECT_THROW(ms::SectionTable{cut}, ms::FormatError);
}

TEST(ModelSections, LayoutOfEachVersion) {
  const std::vector<std::pair<size_t, size_t>> want = {
      {12, 20}, {8, 10}, {8, 2}, {8, 2}};
  for (uint32_t v = 1; v <= kModelFormatVersion; ++v) {
    const ms::RecordLayout layout = ms::LayoutOfVersion(v);
    EXPECT_EQ(layout.stat_bytes, want[v - 1].first) << v;
    EXPECT_EQ(layout.view_bytes, want[v - 1].second) << v;
    EXPECT_EQ(layout.implicit_views, v >= 3) << v;
  }
}

TEST(ModelSections, HeadRoundTrip) {
  const ObjectModel m = QuantizedSampleModel();
  ObjectModel r;
  const ms::HeadCounts counts = ms::ParseHead(ms::EncodeHead(m), &r);
  EXPECT_EQ(counts.num_points, 50u);
  EXPECT_EQ(counts.num_views, 70u);
  EXPECT_EQ(counts.num_cameras, 3u);
  EXPECT_EQ(counts.descriptor_code, "pq32");
  EXPECT_EQ(r.name, m.name);
  EXPECT_EQ(r.feature_options, m.feature_options);
  EXPECT_EQ(r.source, m.source);
  EXPECT_THROW(ms::ParseHead("{}", &r), ms::FormatError);
  EXPECT_THROW(ms::ParseHead("{", &r), ms::FormatError);
}

TEST(ModelSections, ImplicitViewsRoundTrip) {
  const ObjectModel m = SampleModel();
  const ms::RecordLayout layout = ms::LayoutOfVersion(kModelFormatVersion);
  const std::string stat = ms::EncodeStats(m), view = ms::EncodeViews(m);
  ASSERT_EQ(view.size(), m.views.size() * layout.view_bytes);
  const std::vector<ModelView> got = ms::DecodeImplicitViews(
      view, stat, layout, m.views.size(), m.points, m.cameras);
  ASSERT_EQ(got.size(), m.views.size());
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].point_index, m.views[i].point_index);
    EXPECT_EQ(got[i].camera_index, m.views[i].camera_index);
    EXPECT_LT((got[i].direction - m.views[i].direction).norm(), 1e-6);
  }
  // STAT counts 70 views: a header that says 71 is refused.
  EXPECT_THROW(ms::DecodeImplicitViews(view + "xx", stat, layout,
                                       m.views.size() + 1, m.points, m.cameras),
               ms::FormatError);
}

}  // namespace
}  // namespace scm
