#pragma once
// Files written whole or not at all: write to TemporaryPath(path), then CommitFile.
#include <string>

namespace grain {

// Where to write the new content of `path` before committing it.
std::string TemporaryPath(const std::string& path);

// Moves the fully written `temporary` onto `path`: a reader sees the old file or the new
// one, never half of it. On failure removes `temporary` and throws UserError naming `path`.
void CommitFile(const std::string& temporary, const std::string& path);

}  // namespace grain
