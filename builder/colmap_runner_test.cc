#include "builder/colmap_runner.h"

#include <fstream>

#include <gtest/gtest.h>

#include "common/file_util.h"
#include "tests/test_util.h"

namespace scm {
namespace {

TEST(ColmapRunner, VersionOfThePinnedPackage) {
  const ColmapRunner colmap;
  EXPECT_EQ(colmap.version(), "3.8");
  EXPECT_EQ(ParseColmapVersion("COLMAP 3.8 -- Structure-from-Motion"), "3.8");
  EXPECT_EQ(ParseColmapVersion("COLMAP 3.9.1 -- Structure"), "3.9.1");
  EXPECT_EQ(ParseColmapVersion("bash: command not found"), "");
}

TEST(ColmapRunner, RunsAndLogs) {
  test::TempDir dir;
  const ColmapRunner colmap;
  const std::string log = dir.File("colmap.log");
  colmap.Run("database_creator", {"--database_path", dir.File("db.db")}, log);
  EXPECT_TRUE(FileExists(dir.File("db.db")));
  EXPECT_NE(ReadFileBytes(log).find("database_creator"), std::string::npos);
  // The lines a command writes while it runs reach the caller, and only
  // those: not the earlier runs' lines nor the command line the runner logs.
  // (An empty match list makes COLMAP 3.8 print its heading and abort.)
  WriteFileAtomic(dir.File("empty.txt"), "");
  std::vector<std::string> lines;
  EXPECT_THROW(
      colmap.Run("matches_importer",
                 {"--database_path", dir.File("db.db"), "--match_list_path",
                  dir.File("empty.txt"), "--match_type", "raw",
                  "--SiftMatching.use_gpu", "0"},
                 log, [&](const std::string& line) { lines.push_back(line); }),
      std::runtime_error);
  std::string all;
  for (const std::string& l : lines) all += l + "\n";
  EXPECT_NE(all.find("Importing matches"), std::string::npos) << all;
  EXPECT_EQ(all.find("database_creator"), std::string::npos) << all;
  EXPECT_EQ(all.find("$ "), std::string::npos) << all;
  const std::string logged = ReadFileBytes(log);
  EXPECT_EQ(logged.substr(logged.size() - all.size()), all);
}

TEST(ColmapRunner, FailureNamesTheLog) {
  test::TempDir dir;
  const ColmapRunner colmap;
  const std::string log = dir.File("colmap.log");
  try {
    colmap.Run("mapper",
               {"--database_path", dir.File("missing.db"), "--image_path",
                dir.File("none"), "--output_path", dir.File("none")},
               log);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("colmap mapper"), std::string::npos) << msg;
    EXPECT_NE(msg.find(log), std::string::npos) << msg;
  }
}

TEST(ColmapRunner, MissingBinaryNamesThePackage) {
  try {
    ColmapRunner colmap("colmap-that-does-not-exist");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("Debian package 'colmap'"),
              std::string::npos);
  }
  test::TempDir dir;
  const std::string fake = dir.File("fake-colmap");
  std::ofstream(fake) << "#!/bin/sh\necho hello\n";
  ::chmod(fake.c_str(), 0755);
  EXPECT_THROW(ColmapRunner{fake}, std::runtime_error);
}

TEST(ColmapLogProgress, CountsPairsAndRegisteredImagesFromTheLog) {
  std::vector<std::string> said;
  ColmapLogProgress pairs(
      ColmapLogProgress::Kind::kVerifiedPairs, 4,
      [&](const std::string& s) { said.push_back(s); },
      /*every_s=*/0);
  for (const char* line :
       {"==============", "Importing matches", "img_0000.png - img_0001.png",
        "img_0000.png - img_0002.png", "Elapsed time: 0.01 [minutes]"})
    pairs(line);
  EXPECT_EQ(pairs.done(), 2);
  ASSERT_EQ(said.size(), 2u);
  EXPECT_EQ(said.back().rfind("matching: COLMAP verified 2 of 4 pairs (", 0),
            0u)
      << said.back();

  said.clear();
  ColmapLogProgress mapping(
      ColmapLogProgress::Kind::kRegisteredImages, 36,
      [&](const std::string& s) { said.push_back(s); }, 0);
  for (const char* line :
       {"Initializing with image pair #36 and #2", "Registering image #1 (3)",
        "  => Image sees 379 / 783 points", "Registering image #5 (4)"})
    mapping(line);
  EXPECT_EQ(mapping.done(), 4);
  ASSERT_EQ(said.size(), 2u);
  EXPECT_EQ(said.back().rfind("mapping: 4 of 36 images registered (", 0), 0u)
      << said.back();
}

TEST(ColmapLogProgress, MessagesEstimateTheTimeLeft) {
  using Kind = ColmapLogProgress::Kind;
  EXPECT_EQ(ColmapLogProgress::Message(Kind::kVerifiedPairs, 120, 1000, 35),
            "matching: COLMAP verified 120 of 1000 pairs (35 s, about 4 min "
            "left)");
  EXPECT_EQ(ColmapLogProgress::Message(Kind::kRegisteredImages, 10, 40, 20),
            "mapping: 10 of 40 images registered (20 s, at least 60 s left)");
  EXPECT_EQ(ColmapLogProgress::Message(Kind::kVerifiedPairs, 0, 10, 5),
            "matching: COLMAP verified 0 of 10 pairs (5 s)");
  EXPECT_EQ(ColmapLogProgress::Message(Kind::kRegisteredImages, 40, 40, 7200),
            "mapping: 40 of 40 images registered (2.0 h)");
}

}  // namespace
}  // namespace scm
