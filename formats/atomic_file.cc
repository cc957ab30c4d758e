#include "formats/atomic_file.h"

#include <cstdio>
#include <filesystem>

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

}  // namespace grain
