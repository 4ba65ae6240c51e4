#pragma once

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
  void Run(const std::string& command, const std::vector<std::string>& args,
           const std::string& log_path) const;

 private:
  std::string binary_;
  std::string version_;
};

// Parses the version ("3.8") out of `colmap -h` output; empty if absent.
std::string ParseColmapVersion(const std::string& help_output);

}  // namespace scm
