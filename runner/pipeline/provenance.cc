#include "runner/pipeline/provenance.h"

#include <fstream>

#include <Eigen/Core>
#include <hdf5.h>
#include <nlohmann/json.hpp>

#include "common/build_info.h"
#include "formats/store.h"

namespace grain {
namespace {

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("model name", 0) == 0) {
      const size_t colon = line.find(':');
      return colon == std::string::npos ? line : line.substr(colon + 2);
    }
  }
  return "unknown";
}

}  // namespace

Provenance CurrentProvenance(int threads, unsigned long long seed) {
  Provenance out;
  out.version = BuildVersion();
  out.commit = BuildCommit();
  out.build_type = BuildType();
  out.cpu = CpuModel();
  out.threads = threads;
  out.seed = seed;
  out.schema_version = kStoreSchemaVersion;
  out.dependencies = {
      {"eigen", std::to_string(EIGEN_WORLD_VERSION) + "." + std::to_string(EIGEN_MAJOR_VERSION) + "." +
                    std::to_string(EIGEN_MINOR_VERSION)},
      {"hdf5",
       std::to_string(H5_VERS_MAJOR) + "." + std::to_string(H5_VERS_MINOR) + "." + std::to_string(H5_VERS_RELEASE)},
      {"nlohmann_json", std::to_string(NLOHMANN_JSON_VERSION_MAJOR) + "." +
                            std::to_string(NLOHMANN_JSON_VERSION_MINOR) + "." +
                            std::to_string(NLOHMANN_JSON_VERSION_PATCH)},
  };
  return out;
}

}  // namespace grain
