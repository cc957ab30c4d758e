#include "formats/store.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "common/error.h"

namespace grain {

namespace fs = std::filesystem;

std::string ContentHash(const std::vector<std::string>& parts) {
  uint64_t hash = 14695981039346656037ull;
  const auto mix = [&hash](unsigned char byte) {
    hash ^= byte;
    hash *= 1099511628211ull;
  };
  for (const std::string& part : parts) {
    for (unsigned char c : part) mix(c);
    mix(0);
  }
  char text[17];
  std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(hash));
  return text;
}

Store::Store(std::string root) : root_(std::move(root)) {}

std::string Store::StagePath(const std::string& stage, const std::string& hash) const {
  return (fs::path(root_) / stage / hash).string();
}

bool Store::IsComplete(const std::string& stage, const std::string& hash) const {
  return fs::is_regular_file(fs::path(StagePath(stage, hash)) / "summary.json");
}

std::string Store::BeginStage(const std::string& stage, const std::string& hash) const {
  const fs::path temporary = fs::path(root_) / stage / (".tmp-" + hash);
  std::error_code error;
  fs::remove_all(temporary, error);
  fs::create_directories(temporary, error);
  if (error) throw UserError(temporary.string() + ": cannot create the stage folder: " + error.message());
  return temporary.string();
}

void Store::CompleteStage(const std::string& stage, const std::string& hash, const std::string& temporary,
                          const std::string& summary_json) const {
  const fs::path summary = fs::path(temporary) / "summary.json";
  {
    std::ofstream out(summary);
    out << summary_json << "\n";
    out.close();
    if (!out) throw UserError(summary.string() + ": cannot write the stage summary");
  }
  const fs::path final_path = StagePath(stage, hash);
  std::error_code error;
  if (fs::exists(final_path)) fs::remove_all(final_path, error);
  fs::rename(temporary, final_path, error);
  if (error) throw UserError(final_path.string() + ": cannot complete the stage: " + error.message());
}

void Store::Remove(const std::string& stage, const std::string& hash) const {
  std::error_code error;
  fs::remove_all(StagePath(stage, hash), error);
}

}  // namespace grain
