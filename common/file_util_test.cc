#include "common/file_util.h"

#include <sys/stat.h>
#include <filesystem>

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace scm {
namespace {

TEST(WriteFileAtomic, Nominal) {
  test::TempDir dir;
  const std::string path = dir.File("out.bin");
  std::string data(100000, '\0');
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<char>(i * 7);
  WriteFileAtomic(path, data);
  EXPECT_TRUE(FileExists(path));
  EXPECT_EQ(ReadFileBytes(path), data);
  WriteFileAtomic(path, "replaced");
  EXPECT_EQ(ReadFileBytes(path), "replaced");
  // No temporary files left behind.
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    (void)e;
    ++n;
  }
  EXPECT_EQ(n, 1);
}

TEST(WriteFileAtomic, FailureLeavesOldFile) {
  if (::geteuid() == 0) {
    // Root ignores permission bits; use a folder that does not exist instead.
    test::TempDir dir;
    EXPECT_THROW(WriteFileAtomic(dir.File("no/such/dir/x"), "x"),
                 std::runtime_error);
    return;
  }
  test::TempDir dir;
  const std::string path = dir.File("keep.txt");
  WriteFileAtomic(path, "old");
  ::chmod(dir.path().c_str(), 0555);
  EXPECT_THROW(WriteFileAtomic(path, "new"), std::runtime_error);
  ::chmod(dir.path().c_str(), 0755);
  EXPECT_EQ(ReadFileBytes(path), "old");
}

TEST(WriteFileAtomic, ErrorNamesFile) {
  test::TempDir dir;
  const std::string path = dir.File("missing_dir/model.scm");
  try {
    WriteFileAtomic(path, "x");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
  EXPECT_THROW(ReadFileBytes(dir.File("nothing")), std::runtime_error);
  EXPECT_FALSE(FileExists(dir.path().string()));
}

// A name from a crafted file cannot send escape sequences to a terminal.
TEST(SameFile, SeesThroughNamesAndLinks) {
  test::TempDir dir;
  WriteFileAtomic(dir.File("a.txt"), "a");
  WriteFileAtomic(dir.File("b.txt"), "a");
  std::filesystem::create_symlink(dir.File("a.txt"), dir.File("link.txt"));
  std::filesystem::create_hard_link(dir.File("a.txt"), dir.File("hard.txt"));
  EXPECT_TRUE(SameFile(dir.File("a.txt"), dir.File("./a.txt")));
  EXPECT_TRUE(SameFile(dir.File("a.txt"), dir.File("link.txt")));
  EXPECT_TRUE(SameFile(dir.File("a.txt"), dir.File("hard.txt")));
  EXPECT_TRUE(SameFile(dir.path().string(), dir.File(".")));
  EXPECT_FALSE(SameFile(dir.File("a.txt"), dir.File("b.txt")));  // Same bytes.
  EXPECT_FALSE(SameFile(dir.File("a.txt"), dir.File("none.txt")));
  EXPECT_EQ(InputNamedByOutput(dir.File("link.txt"),
                               {dir.File("b.txt"), dir.File("a.txt")}),
            dir.File("a.txt"));
  EXPECT_EQ(InputNamedByOutput(dir.File("new.txt"), {dir.File("a.txt")}), "");
}

TEST(Printable, EscapesControlCharacters) {
  EXPECT_EQ(Printable("mug \x1b[2J\x07 ok\r\n\tend"),
            "mug \\x1b[2J\\x07 ok\\x0d\n\tend");
  EXPECT_EQ(Printable("caf\xc3\xa9 \x7f"), "caf\xc3\xa9 \\x7f");
  EXPECT_EQ(Printable(""), "");
}

}  // namespace
}  // namespace scm
