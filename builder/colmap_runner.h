#pragma once

#include <functional>
#include <string>
#include <vector>

namespace scm {

// The project's only access to the `colmap` command line (Debian package
// `colmap`, 3.8). Every command runs headless (QT_QPA_PLATFORM=offscreen) as
// a child process whose output goes to a log file.
class ColmapRunner {
 public:
  // Finds the binary (a name looked up in PATH, or a path) and reads its
  // version once. Throws std::runtime_error when it is missing (naming the
  // Debian package) or too old (< 3.7).
  explicit ColmapRunner(const std::string& binary = "colmap");

  // "3.8" for COLMAP 3.8.
  const std::string& version() const { return version_; }
  const std::string& binary() const { return binary_; }

  // Runs `colmap <command> <args...>`, appending its stdout and stderr to
  // log_path. Throws std::runtime_error when it cannot start, is killed by a
  // signal, or exits non-zero; the message names the command, the exit
  // status, the log file, and quotes the log's last lines.
  // While it runs, each complete line it writes is passed to on_log_line
  // (when given), a few times a second, from this thread: for progress.
  void Run(const std::string& command, const std::vector<std::string>& args,
           const std::string& log_path,
           const std::function<void(const std::string&)>& on_log_line =
               nullptr) const;

 private:
  std::string binary_;
  std::string version_;
};

// Progress of a long COLMAP step read from its log lines (pass it as
// ColmapRunner::Run's on_log_line): a matches_importer logs each pair it
// verifies ("a.png - b.png"), the mapper each image it registers
// ("Registering image #12 (7)", 7 registered so far). At most every
// `every_s` seconds it says how far the step is, with the time elapsed and
// an estimate of the time left.
class ColmapLogProgress {
 public:
  enum class Kind { kVerifiedPairs, kRegisteredImages };
  ColmapLogProgress(Kind kind, int total,
                    std::function<void(const std::string&)> say,
                    double every_s = 10);
  void operator()(const std::string& line);
  int done() const { return done_; }
  // "matching: COLMAP verified 120 of 1000 pairs (35 s, about 4 min left)".
  static std::string Message(Kind kind, int done, int total, double elapsed_s);

 private:
  Kind kind_;
  int total_;
  std::function<void(const std::string&)> say_;
  double every_s_;
  int done_ = 0;
  double start_s_, last_said_s_;
};

// Parses the version ("3.8") out of `colmap -h` output; empty if absent.
std::string ParseColmapVersion(const std::string& help_output);

}  // namespace scm
