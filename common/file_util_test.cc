#include "common/file_util.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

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

TEST(WriteFileAtomic, FollowsALinkAndReplacesItsTarget) {
  test::TempDir dir;
  const std::string target = dir.File("real.csv");
  const std::string link = dir.File("link.csv");
  WriteFileAtomic(target, "old");
  std::filesystem::create_symlink("real.csv", link);
  WriteFileAtomic(link, "new");
  EXPECT_TRUE(std::filesystem::is_symlink(link));  // The link stays a link.
  EXPECT_EQ(ReadFileBytes(target), "new");
  // A dangling link is followed to the name it gives, as `>` does.
  const std::string dangling = dir.File("dangling.csv");
  std::filesystem::create_symlink("made.csv", dangling);
  WriteFileAtomic(dangling, "made");
  EXPECT_TRUE(std::filesystem::is_symlink(dangling));
  EXPECT_EQ(ReadFileBytes(dir.File("made.csv")), "made");
}

TEST(WriteFileAtomic, KeepsTheReplacedFilesPermissions) {
  test::TempDir dir;
  const std::string path = dir.File("private.csv");
  WriteFileAtomic(path, "old");
  ::chmod(path.c_str(), 0600);
  WriteFileAtomic(path, "new");
  struct stat st;
  ASSERT_EQ(::stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
}

TEST(WriteFileAtomic, WritesAFifoInPlace) {
  test::TempDir dir;
  const std::string fifo = dir.File("pipe");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  std::string received;
  std::thread reader([&] {
    std::ifstream in(fifo, std::ios::binary);
    received.assign(std::istreambuf_iterator<char>(in),
                    std::istreambuf_iterator<char>());
  });
  WriteFileAtomic(fifo, "through the pipe");
  reader.join();
  EXPECT_EQ(received, "through the pipe");
  struct stat st;
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));  // Not replaced by a regular file.
}

// A device node to write to: a private copy of /dev/null or /dev/full in
// `dir` where one can be made (as root), so that a regression cannot destroy
// the system's; else the system's own when this user cannot replace it (not
// root); else empty (the check is skipped).
std::string DeviceToWrite(const test::TempDir& dir, const char* name,
                          unsigned minor) {
  const std::string own = dir.File(name);
  if (::mknod(own.c_str(), S_IFCHR | 0666, makedev(1, minor)) == 0) return own;
  const std::string system = std::string("/dev/") + name;
  return ::geteuid() != 0 && ::access(system.c_str(), W_OK) == 0
             ? system
             : std::string();
}

TEST(WriteFileAtomic, WritesADeviceInPlaceAndReportsItsErrors) {
  test::TempDir dir;
  struct stat st;
  const std::string null = DeviceToWrite(dir, "null", 3);
  if (!null.empty()) {
    WriteFileAtomic(null, "discarded");
    ASSERT_EQ(::stat(null.c_str(), &st), 0);
    EXPECT_TRUE(S_ISCHR(st.st_mode));
  }
  const std::string full = DeviceToWrite(dir, "full", 7);
  if (!full.empty()) {
    try {
      WriteFileAtomic(full, "lost");
      ADD_FAILURE() << "a write to " << full << " did not fail";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(full), std::string::npos);
    }
    ASSERT_EQ(::stat(full.c_str(), &st), 0);
    EXPECT_TRUE(S_ISCHR(st.st_mode));
  }
}

TEST(WriteFileAtomic, WritesThisProcesssOpenFileThroughDevFd) {
  // `--per-frame /dev/stdout > all.txt`: the open file is written through
  // its descriptor, not replaced (which would lose what follows on it).
  test::TempDir dir;
  const std::string path = dir.File("all.txt");
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ASSERT_GE(fd, 0);
  struct stat before, after;
  ASSERT_EQ(::fstat(fd, &before), 0);
  WriteFileAtomic("/dev/fd/" + std::to_string(fd), "per-frame\n");
  ASSERT_EQ(::write(fd, "table\n", 6), 6);  // What the tool prints next.
  ::close(fd);
  ASSERT_EQ(::stat(path.c_str(), &after), 0);
  EXPECT_EQ(before.st_ino, after.st_ino);
  EXPECT_EQ(ReadFileBytes(path), "per-frame\ntable\n");
}

TEST(WriteFileAtomic, RefusesAFolder) {
  test::TempDir dir;
  const std::string folder = dir.File("out");
  std::filesystem::create_directory(folder);
  EXPECT_THROW(WriteFileAtomic(folder, "x"), std::runtime_error);
  EXPECT_TRUE(std::filesystem::is_directory(folder));
}

TEST(Printable, EscapesC1ControlsAndInvalidBytes) {
  // U+009B (CSI) and U+0085 (NEL) in UTF-8, and a lone 0x9b byte.
  EXPECT_EQ(Printable("a\xc2\x9b"
                      "2Jb\xc2\x85"
                      "c"),
            "a\\xc2\\x9b2Jb\\xc2\\x85c");
  EXPECT_EQ(Printable("x\x9b[2Jy"), "x\\x9b[2Jy");
  // Printable characters beyond ASCII stay (U+00A0 and after).
  EXPECT_EQ(Printable("\xc2\xa0\xe2\x82\xac\xf0\x9f\x99\x82"),
            "\xc2\xa0\xe2\x82\xac\xf0\x9f\x99\x82");
  // Overlong and surrogate forms are not valid UTF-8.
  EXPECT_EQ(Printable("\xc0\xaf"), "\\xc0\\xaf");
  EXPECT_EQ(Printable("\xed\xa0\x80"), "\\xed\\xa0\\x80");
}

TEST(Utf8, InvalidBytesAreEscapedAndValidTextKept) {
  EXPECT_TRUE(IsValidUtf8("frame_0001.png"));
  EXPECT_TRUE(IsValidUtf8("caf\xc3\xa9"));
  EXPECT_FALSE(IsValidUtf8("bad\xff\xfe.png"));
  EXPECT_FALSE(IsValidUtf8("cut\xc3"));
  EXPECT_EQ(EscapeInvalidUtf8("bad\xff\xfe.png"), "bad\\xff\\xfe.png");
  EXPECT_EQ(EscapeInvalidUtf8("caf\xc3\xa9"), "caf\xc3\xa9");
  EXPECT_EQ(EscapeInvalidUtf8("cut\xc3"), "cut\\xc3");
  EXPECT_TRUE(IsValidUtf8(EscapeInvalidUtf8("\x80\xc3(\xf5")));
}

}  // namespace scm
