#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace scm {

// True when path names an existing regular file.
bool FileExists(const std::string& path);

// True when both paths exist and name the same file or folder (device and
// inode): different names for it (a link, "./x", "../d/x") are seen
// through.
bool SameFile(const std::string& a, const std::string& b);

// The first of `inputs` that is the same file or folder as `output`
// (SameFile), or empty: for refusing an output that would overwrite an
// input.
std::string InputNamedByOutput(const std::string& output,
                               const std::vector<std::string>& inputs);

// Reads a whole file into memory. Throws std::runtime_error naming the file.
std::string ReadFileBytes(const std::string& path);

// Text from a file (a model's name, an error message quoting a file) made
// safe for a terminal: control characters other than newline and tab
// (escape sequences among them) become \xNN, so a crafted file cannot drive
// the user's terminal.
std::string Printable(const std::string& text);

// Writes data to path atomically: the bytes go to a temporary file in the
// same folder, which is flushed to disk (fsync) and renamed over path, so a
// reader sees either the old file or the complete new one, never a partial
// one. On failure the temporary file is removed, an existing file at path is
// untouched, and std::runtime_error names the file and the cause.
void WriteFileAtomic(const std::string& path, std::string_view data);

}  // namespace scm
