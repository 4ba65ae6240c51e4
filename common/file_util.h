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
// safe for a terminal: control characters other than newline and tab (C0,
// DEL and the C1 controls U+0080-U+009F, escape sequences among them) and
// bytes that are not valid UTF-8 become \xNN, one per byte, so a crafted
// file cannot drive the user's terminal.
std::string Printable(const std::string& text);

// True when text is valid UTF-8 (shortest forms, no surrogates).
bool IsValidUtf8(std::string_view text);

// Text made valid UTF-8 for JSON: each byte that does not belong to a valid
// UTF-8 sequence becomes the four characters \xNN; valid text is unchanged.
std::string EscapeInvalidUtf8(std::string_view text);

// Writes data to path atomically: the bytes go to a temporary file in the
// same folder, which is flushed to disk (fsync) and renamed over path, so a
// reader sees either the old file or the complete new one, never a partial
// one. On failure the temporary file is removed, an existing file at path is
// untouched, and std::runtime_error names the file and the cause. Only a
// regular file is ever replaced (keeping its permissions): a symbolic link is
// followed and the file it names is replaced, a FIFO or a device (a
// terminal, /dev/null, /dev/full) is written in place, and a folder is an
// error.
void WriteFileAtomic(const std::string& path, std::string_view data);

}  // namespace scm
