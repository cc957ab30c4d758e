#include "formats/atomic_file.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/error.h"

namespace grain {

std::string TemporaryPath(const std::string& path) { return path + ".tmp"; }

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
    std::ofstream file(temporary, std::ios::binary);
    file << bytes;
    file.close();
    if (!file) {
      std::remove(temporary.c_str());
      throw UserError(path + ": cannot write");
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
