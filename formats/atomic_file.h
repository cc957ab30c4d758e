#pragma once
// Files written whole or not at all: WriteFileAtomically (a temporary file, then CommitFile),
// folders likewise (WriteFolderAtomically). And the one whole-file read.
#include <functional>
#include <iosfwd>
#include <string>

namespace grain {

// Where to write the new content of `path` before committing it: `path`.tmp.<pid>.
std::string TemporaryPath(const std::string& path);

// "<path>: cannot write (<the reason errno gives>)", for a write that failed.
std::string WriteFailure(const std::string& path);

// Moves the fully written `temporary` onto `path`: a reader sees the old file or the new
// one, never half of it. On failure removes `temporary` and throws UserError naming `path`.
void CommitFile(const std::string& temporary, const std::string& path);

// Writes `path` whole or not at all: `write` fills a stream on its temporary file; when the
// stream fails (open, write or close), the temporary file is removed and UserError names
// `path` and the reason. Otherwise CommitFile.
void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);
// The same with `bytes` as the whole content.
void WriteFileAtomically(const std::string& path, const std::string& bytes);

// Runs `fill` on a fresh temporary folder beside `folder` and renames it onto `folder` (new,
// or an empty folder) when `fill` returns: a command that fails half-way leaves nothing
// under its --out. On an exception the temporary folder is removed and the exception goes on.
void WriteFolderAtomically(const std::string& folder, const std::function<void(const std::string&)>& fill);

// The bytes of `path`; "" when it cannot be read.
std::string ReadWholeFile(const std::string& path);

// Throws UserError("<path>: <why>, not <what>") unless `path` is a regular file (a symbolic
// link to one included) that this process may read: no such file, a folder, a FIFO or a
// device (reading one would block or never end), or unreadable, each said as it is.
void RequireReadableFile(const std::string& path, const std::string& what);

}  // namespace grain
