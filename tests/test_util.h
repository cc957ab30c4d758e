#pragma once
// Helpers shared by the tests: seeded random clouds and the reference data folder.
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "common/positions.h"

namespace grain::testing {

// N points uniform in the box [0, extent) (m), from a seeded generator.
inline Positionsd RandomCloud(int n, uint64_t seed, Eigen::RowVector3d extent = {0.1, 0.2, 0.05},
                              Eigen::RowVector3d offset = Eigen::RowVector3d::Zero()) {
  std::mt19937_64 generator(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Positionsd points(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) points(i, d) = offset(d) + extent(d) * unit(generator);
  }
  return points;
}

inline std::string DataPath(const std::string& relative) {
  return std::string(GRAIN_TEST_DATA_DIR) + "/" + relative;
}

inline nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return nlohmann::json::parse(text.str());
}

}  // namespace grain::testing
