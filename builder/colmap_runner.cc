#include "builder/colmap_runner.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <stdexcept>

#include "common/file_util.h"
#include "common/strings.h"
#include "common/timing.h"

extern char** environ;

namespace scm {
namespace {

std::string FindInPath(const std::string& name) {
  if (name.find('/') != std::string::npos) {
    return ::access(name.c_str(), X_OK) == 0 ? name : "";
  }
  const char* path = std::getenv("PATH");
  std::stringstream ss(path ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(ss, dir, ':')) {
    if (dir.empty()) continue;
    const std::string candidate = dir + "/" + name;
    struct stat st;
    if (::stat(candidate.c_str(), &st) == 0 && S_ISREG(st.st_mode) &&
        ::access(candidate.c_str(), X_OK) == 0) {
      return candidate;
    }
  }
  return "";
}

// The child's environment: ours plus headless Qt, and glog's own log
// files in `glog_dir` (a folder removed after the run: everything they hold
// also goes to stderr, so into the log file) instead of /tmp, where COLMAP
// would leave two files behind on every run.
std::vector<std::string> ChildEnvironment(const std::string& glog_dir) {
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) {
    if (std::strncmp(*e, "QT_QPA_PLATFORM=", 16) != 0 &&
        std::strncmp(*e, "GLOG_log_dir=", 13) != 0)
      env.emplace_back(*e);
  }
  env.emplace_back("QT_QPA_PLATFORM=offscreen");
  env.emplace_back("GLOG_log_dir=" + glog_dir);
  return env;
}

// Follows a log file from an offset: each call passes the complete lines
// written since the last one.
class LogFollower {
 public:
  LogFollower(const std::string& path, off_t offset,
              const std::function<void(const std::string&)>* on_line)
      : on_line_(on_line), offset_(offset) {
    if (on_line_ && *on_line_) fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  }
  ~LogFollower() {
    if (fd_ >= 0) ::close(fd_);
  }
  LogFollower(const LogFollower&) = delete;
  LogFollower& operator=(const LogFollower&) = delete;

  void Poll() {
    if (fd_ < 0) return;
    char buf[8192];
    for (;;) {
      const ssize_t n = ::pread(fd_, buf, sizeof(buf), offset_);
      if (n <= 0) break;
      offset_ += n;
      pending_.append(buf, static_cast<size_t>(n));
    }
    size_t start = 0;
    for (size_t nl; (nl = pending_.find('\n', start)) != std::string::npos;
         start = nl + 1) {
      // Progress is best effort: a callback that fails must not leave the
      // child running unattended.
      try {
        (*on_line_)(pending_.substr(start, nl - start));
      } catch (...) {
      }
    }
    pending_.erase(0, start);
  }

 private:
  const std::function<void(const std::string&)>* on_line_;
  int fd_ = -1;
  off_t offset_;
  std::string pending_;
};

// Spawns argv with stdout and stderr going to log_fd; returns the wait
// status. While the child runs, `follower` (when given) is polled.
int SpawnAndWait(const std::vector<std::string>& argv, int log_fd,
                 LogFollower* follower = nullptr) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, log_fd, STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, log_fd, STDERR_FILENO);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null",
                                   O_RDONLY, 0);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  char glog_dir[] = "/tmp/scm_colmap_glog_XXXXXX";
  if (!::mkdtemp(glog_dir)) {
    throw std::runtime_error(std::string("cannot create a temporary folder: ") +
                             std::strerror(errno));
  }
  struct RemoveOnExit {
    std::string dir;
    ~RemoveOnExit() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  } remove_glog_dir{glog_dir};
  std::vector<std::string> env_strings = ChildEnvironment(glog_dir);
  std::vector<char*> env;
  for (auto& e : env_strings) env.push_back(e.data());
  env.push_back(nullptr);
  pid_t pid = 0;
  const int rc =
      posix_spawn(&pid, args[0], &actions, nullptr, args.data(), env.data());
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) {
    throw std::runtime_error(argv[0] + ": cannot start: " + std::strerror(rc));
  }
  int status = 0;
  for (;;) {
    const pid_t done = ::waitpid(pid, &status, follower ? WNOHANG : 0);
    if (done == pid) break;
    if (done < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(argv[0] +
                               ": waitpid failed: " + std::strerror(errno));
    }
    follower->Poll();
    ::usleep(200 * 1000);
  }
  if (follower) follower->Poll();
  return status;
}

std::string LastLines(const std::string& path, int n) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    lines.push_back(line);
    if (static_cast<int>(lines.size()) > n) lines.erase(lines.begin());
  }
  std::string out;
  for (const auto& l : lines) out += "\n    " + l;
  return out;
}

}  // namespace

namespace {

// Seconds on the steady clock (since its epoch): differences are elapsed
// times.
double NowSeconds() { return timing::Ms(timing::Clock::time_point{}) / 1000; }

std::string Duration(double s) {
  if (s < 90) return Format("%.0f s", s);
  if (s < 5400) return Format("%.0f min", s / 60);
  return Format("%.1f h", s / 3600);
}

}  // namespace

ColmapLogProgress::ColmapLogProgress(
    Kind kind, int total, std::function<void(const std::string&)> say,
    double every_s)
    : kind_(kind),
      total_(total),
      say_(std::move(say)),
      every_s_(every_s),
      start_s_(NowSeconds()),
      last_said_s_(start_s_) {}

void ColmapLogProgress::operator()(const std::string& line) {
  static const std::regex kPair(R"(^\S+ - \S+$)");
  static const std::regex kRegistered(R"(^Registering image #\d+ \((\d+)\))");
  std::smatch m;
  if (kind_ == Kind::kVerifiedPairs) {
    if (!std::regex_match(line, kPair)) return;
    ++done_;
  } else {
    if (!std::regex_search(line, m, kRegistered) || m[1].length() > 6) return;
    done_ = std::stoi(m[1].str());
  }
  const double now = NowSeconds();
  if (now - last_said_s_ < every_s_ || !say_) return;
  last_said_s_ = now;
  say_(Message(kind_, done_, total_, now - start_s_));
}

std::string ColmapLogProgress::Message(Kind kind, int done, int total,
                                       double elapsed_s) {
  const bool pairs = kind == Kind::kVerifiedPairs;
  std::string out = pairs ? "matching: COLMAP verified " : "mapping: ";
  out += std::to_string(done) + " of " + std::to_string(total) +
         (pairs ? " pairs (" : " images registered (") + Duration(elapsed_s);
  // Pairs take about the same time each; registration slows down as the
  // model grows, so its estimate is a lower bound.
  if (done > 0 && done < total) {
    out += std::string(pairs ? ", about " : ", at least ") +
           Duration(elapsed_s / done * (total - done)) + " left";
  }
  return out + ")";
}

std::string ParseColmapVersion(const std::string& help_output) {
  std::smatch m;
  static const std::regex kVersion(R"(COLMAP\s+(\d+\.\d+(\.\d+)?))");
  if (std::regex_search(help_output, m, kVersion)) return m[1].str();
  return "";
}

ColmapRunner::ColmapRunner(const std::string& binary) {
  binary_ = FindInPath(binary);
  if (binary_.empty()) {
    throw std::runtime_error(
        "'" + binary +
        "' not found: install COLMAP 3.8 (Debian package 'colmap', which "
        "scripts/setup.sh installs) or pass its path");
  }
  // Read the version from `colmap -h` through a temporary log.
  char tmpl[] = "/tmp/scm_colmap_version_XXXXXX";
  const int fd = ::mkstemp(tmpl);
  if (fd < 0) throw std::runtime_error("cannot create a temporary file");
  const int status = SpawnAndWait({binary_, "-h"}, fd);
  ::close(fd);
  std::string output;
  try {
    output = ReadFileBytes(tmpl);
  } catch (...) {
  }
  ::unlink(tmpl);
  (void)status;  // `colmap -h` exits 0 or 1 depending on the build.
  version_ = ParseColmapVersion(output);
  if (version_.empty()) {
    throw std::runtime_error(binary_ +
                             ": does not look like COLMAP (no version in `" +
                             binary + " -h`)");
  }
  const int major = std::atoi(version_.c_str());
  const int minor = std::atoi(version_.c_str() + version_.find('.') + 1);
  if (major < 3 || (major == 3 && minor < 7)) {
    throw std::runtime_error(binary_ + ": COLMAP " + version_ +
                             " is too old; 3.8 (Debian 12) is required");
  }
}

void ColmapRunner::Run(
    const std::string& command, const std::vector<std::string>& args,
    const std::string& log_path,
    const std::function<void(const std::string&)>& on_log_line) const {
  const int fd = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd < 0) {
    throw std::runtime_error(log_path +
                             ": cannot open log file: " + std::strerror(errno));
  }
  std::vector<std::string> argv = {binary_, command};
  argv.insert(argv.end(), args.begin(), args.end());
  std::string line = "\n$";
  for (const auto& a : argv) line += " " + a;
  line += "\n";
  if (::write(fd, line.data(), line.size()) < 0) {
    // Logging the command line is best effort.
  }
  int status = 0;
  try {
    LogFollower follower(log_path, ::lseek(fd, 0, SEEK_END), &on_log_line);
    status = SpawnAndWait(argv, fd, on_log_line ? &follower : nullptr);
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  std::string why;
  if (WIFSIGNALED(status)) {
    why = "was killed by signal " + std::to_string(WTERMSIG(status));
  } else if (WIFEXITED(status) && WEXITSTATUS(status) != 0) {
    why = "exited with status " + std::to_string(WEXITSTATUS(status));
  }
  if (!why.empty()) {
    throw std::runtime_error("colmap " + command + " " + why + " (log: " +
                             log_path + ")" + LastLines(log_path, 6));
  }
}

}  // namespace scm
