#include "formats/atomic_file.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/error.h"

namespace grain {

// One name per process: two processes writing the same file do not write into one temporary.
std::string TemporaryPath(const std::string& path) { return path + ".tmp." + std::to_string(getpid()); }

std::string WriteFailure(const std::string& path) {
  return path + ": cannot write" + (errno != 0 ? std::string(" (") + std::strerror(errno) + ")" : "");
}

void CommitFile(const std::string& temporary, const std::string& path) {
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error) {
    std::remove(temporary.c_str());
    throw UserError(path + ": cannot move the written file into place: " + error.message());
  }
}

void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write) {
  const std::string temporary = TemporaryPath(path);
  {
    errno = 0;
    std::ofstream file(temporary, std::ios::binary | std::ios::trunc);
    if (file) write(file);
    file.close();
    if (!file) {
      const std::string message = WriteFailure(path);
      std::remove(temporary.c_str());
      throw UserError(message);
    }
  }
  CommitFile(temporary, path);
}

void WriteFileAtomically(const std::string& path, const std::string& bytes) {
  WriteFileAtomically(path, [&bytes](std::ostream& out) { out << bytes; });
}

void WriteFolderAtomically(const std::string& folder, const std::function<void(const std::string&)>& fill) {
  namespace fs = std::filesystem;
  const fs::path target = fs::path(folder).lexically_normal();
  const fs::path temporary = TemporaryPath((target.has_filename() ? target : target.parent_path()).string());
  std::error_code error;
  fs::remove_all(temporary, error);
  if (!target.parent_path().empty()) fs::create_directories(target.parent_path(), error);
  if (!fs::create_directory(temporary, error)) {
    throw UserError(folder + ": cannot create a folder beside it: " + error.message());
  }
  try {
    fill(temporary.string());
  } catch (...) {
    fs::remove_all(temporary, error);
    throw;
  }
  fs::rename(temporary, target, error);  // onto a new path, or an empty folder
  if (error) {
    fs::remove_all(temporary, error);
    throw UserError(folder + ": cannot move the written folder into place: " + error.message());
  }
}

void RequireReadableFile(const std::string& path, const std::string& what) {
  std::error_code error;
  const std::filesystem::file_status status = std::filesystem::status(path, error);
  if (!std::filesystem::exists(status)) {
    if (error && error != std::errc::no_such_file_or_directory) {
      throw UserError(path + ": cannot be read (" + error.message() + "), not " + what);
    }
    throw UserError(path + ": no such file (" + what + ")");
  }
  if (std::filesystem::is_directory(status)) throw UserError(path + ": is a folder, not " + what);
  if (!std::filesystem::is_regular_file(status)) {
    const char* kind = std::filesystem::is_fifo(status)             ? "a FIFO"
                       : std::filesystem::is_character_file(status) ? "a character device"
                       : std::filesystem::is_block_file(status)     ? "a block device"
                       : std::filesystem::is_socket(status)         ? "a socket"
                                                                    : "something other than a file";
    throw UserError(path + ": is " + std::string(kind) + ", not " + what + " (grain reads regular files)");
  }
  if (access(path.c_str(), R_OK) != 0) {
    throw UserError(path + ": cannot be read (" + std::strerror(errno) + "), not " + what);
  }
}

std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace grain
