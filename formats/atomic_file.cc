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

void WriteFileAtomically(const std::string& path, const std::string& bytes) {
  const std::string temporary = TemporaryPath(path);
  {
    errno = 0;
    std::ofstream file(temporary, std::ios::binary);
    file << bytes;
    file.close();
    if (!file) {
      const std::string message = WriteFailure(path);
      std::remove(temporary.c_str());
      throw UserError(message);
    }
  }
  CommitFile(temporary, path);
}

std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace grain
