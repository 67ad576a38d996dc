// Whole-file reads and atomic writes: a write goes to "<path>.tmp.<pid>" in the same folder,
// is flushed and fsync'ed, then renamed over `path`, so a crash at any moment leaves
// either the old file or the new one, never a half-written one.
#pragma once

#include <string>

namespace srpose {

std::string ReadFile(const std::string& path);
void WriteFileAtomic(const std::string& path, const std::string& bytes);
// Throws with the folder name unless `dir` exists (created if needed) and is writable.
void EnsureWritableDir(const std::string& dir);

}  // namespace srpose
