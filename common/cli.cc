#include "common/cli.h"

#include <csignal>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <stdexcept>

#include "common/file_util.h"
#include "common/image_io.h"

namespace scm {

int ExitCodeOf(const char* name, const std::function<int()>& work) {
  try {
    return work();
  } catch (const std::invalid_argument& e) {
    std::cerr << name << ": error: " << Printable(e.what()) << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << name << ": error: " << Printable(e.what()) << "\n";
    return 1;
  }
}

int RunTool(const char* name, int (*body)(int, char**), int argc, char** argv) {
  std::signal(SIGPIPE, SIG_IGN);
  SetDecoderPixelLimit();
  int rc;
  try {
    rc = body(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << name << ": error: " << Printable(e.what()) << "\n";
    rc = 1;
  }
  // Both streams: tools print with iostreams and with printf.
  errno = 0;
  std::cout.flush();
  const bool cout_failed = !std::cout;
  const int saved = errno;
  const bool stdout_failed = std::fflush(stdout) != 0 || std::ferror(stdout);
  // A body that failed has said why (a write it saw fail among it).
  if (rc == 0 && (cout_failed || stdout_failed)) {
    const int err = stdout_failed ? errno : saved;
    std::cerr << name << ": error: standard output: write failed"
              << (err != 0 ? std::string(": ") + std::strerror(err)
                           : std::string(" (disk full or output closed)"))
              << "\n";
    return 1;
  }
  return rc;
}

}  // namespace scm
