#include "common/file_util.h"

#include <cstdio>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#include "common/strings.h"

namespace scm {
namespace {

std::runtime_error Errno(const std::string& path, const std::string& what) {
  return std::runtime_error(path + ": " + what + ": " + std::strerror(errno));
}

}  // namespace

bool FileExists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

bool SameFile(const std::string& a, const std::string& b) {
  struct stat sa, sb;
  return ::stat(a.c_str(), &sa) == 0 && ::stat(b.c_str(), &sb) == 0 &&
         sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

std::string InputNamedByOutput(const std::string& output,
                               const std::vector<std::string>& inputs) {
  for (const std::string& input : inputs)
    if (SameFile(output, input)) return input;
  return std::string();
}

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw std::runtime_error(path + ": cannot open for reading");
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) {
    throw std::runtime_error(path + ": read error");
  }
  return ss.str();
}

namespace {

// Writes all of data to fd; false with errno set on failure.
bool WriteAll(int fd, std::string_view data) {
  size_t written = 0;
  while (written < data.size()) {
    const ssize_t n = ::write(fd, data.data() + written, data.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    written += static_cast<size_t>(n);
  }
  return true;
}

// The file a chain of symbolic links ends at (which may not exist yet: a
// dangling link is followed to the name it gives, as the shell's `>` does).
// Empty for a link into /proc or /dev/fd (/dev/stdout, a process's open
// file): what it names is an open file, to be written through the link in
// place, never replaced (replacing it would unlink the file under the open
// descriptor and lose what is written to it afterwards).
std::string FollowLinks(const std::string& path) {
  namespace fs = std::filesystem;
  fs::path p(path);
  const auto is_magic = [](const std::string& s) {
    return s.rfind("/proc/", 0) == 0 || s.rfind("/dev/fd/", 0) == 0 ||
           s.find(":[") != std::string::npos;  // pipe:[N], socket:[N].
  };
  for (int hops = 0; hops < 40; ++hops) {
    if (is_magic(p.string())) return std::string();
    struct stat st;
    if (::lstat(p.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return p.string();
    std::error_code ec;
    const fs::path link = fs::read_symlink(p, ec);
    if (ec)
      throw std::runtime_error(path +
                               ": cannot read the link: " + ec.message());
    if (is_magic(link.string())) return std::string();
    p = link.is_absolute() ? link : p.parent_path() / link;
  }
  throw std::runtime_error(path + ": too many levels of symbolic links");
}

// The descriptor a name of this process's open file stands for
// (/dev/stdout 1, /dev/stderr 2, /dev/fd/N and /proc/self/fd/N N), or -1.
int OwnDescriptor(const std::string& path) {
  if (path == "/dev/stdout") return STDOUT_FILENO;
  if (path == "/dev/stderr") return STDERR_FILENO;
  for (const char* prefix : {"/dev/fd/", "/proc/self/fd/"}) {
    const std::string p(prefix);
    if (path.rfind(p, 0) != 0 || path.size() == p.size() ||
        path.size() > p.size() + 6)
      continue;
    const std::string digits = path.substr(p.size());
    if (digits.find_first_not_of("0123456789") != std::string::npos) continue;
    return std::stoi(digits);
  }
  return -1;
}

// A FIFO, a terminal or another device: written in place (there is nothing
// to replace atomically, and replacing it would destroy it).
void WriteInPlace(const std::string& path, std::string_view data) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_NOCTTY | O_CLOEXEC);
  if (fd < 0) throw Errno(path, "cannot open for writing");
  if (!WriteAll(fd, data)) {
    const auto err = Errno(path, "write failed");
    ::close(fd);
    throw err;
  }
  if (::close(fd) != 0) throw Errno(path, "close failed");
}

}  // namespace

void WriteFileAtomic(const std::string& path, std::string_view data) {
  namespace fs = std::filesystem;
  // A link is followed, and the file it names is replaced (the link stays).
  const std::string file = FollowLinks(path);
  if (file.empty()) {
    // An open file (/dev/stdout, /dev/fd/3): this process's own descriptor
    // is written (sharing its offset, as `>>` or a pipe expects); another
    // process's, through the link.
    const int fd = OwnDescriptor(path);
    if (fd < 0) {
      WriteInPlace(path, data);
      return;
    }
    if (fd == STDOUT_FILENO) std::fflush(stdout);
    if (!WriteAll(fd, data)) throw Errno(path, "write failed");
    return;
  }
  struct stat existing;
  const bool exists = ::stat(file.c_str(), &existing) == 0;
  if (exists && S_ISDIR(existing.st_mode))
    throw std::runtime_error(path + ": is a folder, not a file");
  if (exists && !S_ISREG(existing.st_mode)) {
    WriteInPlace(file, data);
    return;
  }
  const fs::path target(file);
  fs::path dir = target.parent_path();
  if (dir.empty()) dir = ".";
  // A name unique to this process and call: several writers may race.
  std::random_device rd;
  const std::string tmp =
      (dir / ("." + target.filename().string() + ".tmp." +
              std::to_string(::getpid()) + "." + std::to_string(rd())))
          .string();
  const int fd =
      ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0)
    throw Errno(path, "cannot create temporary file in " + dir.string());
  // A replaced file keeps its permissions.
  if (exists) (void)::fchmod(fd, existing.st_mode & 07777);
  if (!WriteAll(fd, data)) {
    const auto err = Errno(path, "write failed");
    ::close(fd);
    ::unlink(tmp.c_str());
    throw err;
  }
  if (::fsync(fd) != 0) {
    const auto err = Errno(path, "fsync failed");
    ::close(fd);
    ::unlink(tmp.c_str());
    throw err;
  }
  if (::close(fd) != 0) {
    const auto err = Errno(path, "close failed");
    ::unlink(tmp.c_str());
    throw err;
  }
  if (::rename(tmp.c_str(), file.c_str()) != 0) {
    const auto err = Errno(path, "cannot rename temporary file into place");
    ::unlink(tmp.c_str());
    throw err;
  }
  // Make the rename itself durable.
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

namespace {

// The length of the valid UTF-8 sequence (shortest form, no surrogates, at
// most U+10FFFF) that starts at text[i], or 0 when the byte there starts
// none; *code is its code point.
size_t Utf8Sequence(std::string_view text, size_t i, uint32_t* code) {
  const auto byte = [&](size_t k) {
    return static_cast<unsigned char>(text[k]);
  };
  const unsigned char c = byte(i);
  size_t n;
  uint32_t cp;
  if (c < 0x80) {
    *code = c;
    return 1;
  } else if (c >= 0xc2 && c <= 0xdf) {
    n = 2, cp = c & 0x1f;
  } else if (c >= 0xe0 && c <= 0xef) {
    n = 3, cp = c & 0x0f;
  } else if (c >= 0xf0 && c <= 0xf4) {
    n = 4, cp = c & 0x07;
  } else {
    return 0;
  }
  if (i + n > text.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    if ((byte(i + k) & 0xc0) != 0x80) return 0;
    cp = (cp << 6) | (byte(i + k) & 0x3f);
  }
  if ((n == 3 && cp < 0x800) || (n == 4 && cp < 0x10000) || cp > 0x10ffff ||
      (cp >= 0xd800 && cp <= 0xdfff))
    return 0;
  *code = cp;
  return n;
}

void AppendHexByte(unsigned char c, std::string* out) {
  *out += Format("\\x%02x", c);
}

}  // namespace

bool IsValidUtf8(std::string_view text) {
  uint32_t code;
  for (size_t i = 0; i < text.size();) {
    const size_t n = Utf8Sequence(text, i, &code);
    if (n == 0) return false;
    i += n;
  }
  return true;
}

std::string EscapeInvalidUtf8(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  uint32_t code;
  for (size_t i = 0; i < text.size();) {
    const size_t n = Utf8Sequence(text, i, &code);
    if (n == 0) {
      AppendHexByte(static_cast<unsigned char>(text[i]), &out);
      ++i;
    } else {
      out.append(text.substr(i, n));
      i += n;
    }
  }
  return out;
}

std::string Printable(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  uint32_t code;
  const std::string_view view(text);
  for (size_t i = 0; i < view.size();) {
    const size_t n = Utf8Sequence(view, i, &code);
    const bool control =
        n > 0 && ((code < 0x20 && code != '\n' && code != '\t') ||
                  (code >= 0x7f && code <= 0x9f));
    if (n == 0) {
      AppendHexByte(static_cast<unsigned char>(view[i]), &out);
      ++i;
    } else if (control) {
      for (size_t k = 0; k < n; ++k)
        AppendHexByte(static_cast<unsigned char>(view[i + k]), &out);
      i += n;
    } else {
      out.append(view.substr(i, n));
      i += n;
    }
  }
  return out;
}

}  // namespace scm
