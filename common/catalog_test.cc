#include "common/catalog.h"

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "common/file_util.h"
#include "tests/test_util.h"

namespace scm {
namespace {

// Whether reading `text` as a manifest fails with a message containing
// `what` (and the file's path).
void ExpectRefused(const std::string& text, const std::string& what) {
  test::TempDir dir;
  const std::string path = dir.File("catalog.json");
  WriteFileAtomic(path, text);
  try {
    ReadCatalog(path);
    ADD_FAILURE() << "accepted: " << text;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

TEST(Catalog, ManifestRoundTripsWithRelativePaths) {
  test::TempDir dir;
  Catalog c;
  c.objects.push_back({"mug", 3, dir.File("models/mug.scm"),
                       dir.File("photos/mug"), dir.File("photos/mug/masks"),
                       dir.File("photos/mug/camera.yaml")});
  c.objects.push_back({"box", 0, "/elsewhere/box.scm", "", "", ""});
  const std::string text = CatalogJson(c, dir.path());
  // Paths under the manifest's folder are written relative to it.
  EXPECT_NE(text.find("\"models/mug.scm\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"/elsewhere/box.scm\""), std::string::npos) << text;
  const std::string path = dir.File("catalog.json");
  WriteFileAtomic(path, text);
  const Catalog back = ReadCatalog(path);
  ASSERT_EQ(back.objects.size(), 2u);
  EXPECT_EQ(back.objects[0].name, "mug");
  EXPECT_EQ(back.objects[0].id, 3);
  EXPECT_EQ(back.objects[0].model, dir.File("models/mug.scm"));
  EXPECT_EQ(back.objects[0].camera, dir.File("photos/mug/camera.yaml"));
  EXPECT_EQ(back.objects[1].id, 0);
  EXPECT_EQ(back.objects[1].model, "/elsewhere/box.scm");
  EXPECT_TRUE(back.objects[1].images.empty());
}

TEST(Catalog, FolderOfModels) {
  test::TempDir dir;
  WriteFileAtomic(dir.File("b.scm"), "x");
  WriteFileAtomic(dir.File("a.scm"), "x");
  WriteFileAtomic(dir.File("notes.txt"), "x");
  std::filesystem::create_directory(dir.File("c.scm"));  // Not a file.
  const Catalog c = ReadCatalog(dir.path());
  ASSERT_EQ(c.objects.size(), 2u);
  EXPECT_EQ(c.objects[0].name, "a");
  EXPECT_EQ(c.objects[1].name, "b");
  EXPECT_EQ(c.objects[1].model, dir.File("b.scm"));
}

TEST(Catalog, EmptyFolderIsRefused) {
  test::TempDir dir;
  EXPECT_THROW(ReadCatalog(dir.path()), std::runtime_error);
}

TEST(Catalog, BadManifestsAreRefusedWithTheReason) {
  ExpectRefused("{", "not a catalog manifest");
  ExpectRefused("[1, 2]", "no \"objects\" list");
  ExpectRefused(R"({"objects": []})", "no objects");
  ExpectRefused(R"({"catalog": 2, "objects": [{"model": "a.scm"}]})",
                "version");
  ExpectRefused(R"({"objects": [{"name": "a"}]})", "object 1: no \"model\"");
  ExpectRefused(R"({"objects": [{"model": 5}]})", "not a string");
  ExpectRefused(R"({"objects": [{"model": "a.scm", "id": 0}]})",
                "positive integer");
  ExpectRefused(R"({"objects": [{"model": "a.scm", "id": "1"}]})",
                "positive integer");
  ExpectRefused(R"({"objects": [{"model": "x/a.scm"}, {"model": "y/a.scm"}]})",
                "'a' is used twice");
  ExpectRefused(
      R"({"objects": [{"model": "a.scm", "id": 4}, {"model": "b.scm", "id": 4}]})",
      "id 4 is used twice");
}

TEST(Catalog, MissingManifestNamesTheFile) {
  try {
    ReadCatalog("/nonexistent/catalog.json");
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/catalog.json"),
              std::string::npos);
  }
}

}  // namespace
}  // namespace scm
