#pragma once

#include <string>
#include <string_view>

namespace scm {

// True when path names an existing regular file.
bool FileExists(const std::string& path);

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
