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

}  // namespace
}  // namespace scm
