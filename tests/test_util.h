#pragma once
// Helpers shared by the tests: seeded random clouds and the reference data folder.
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "common/error.h"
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

// A rows x cols matrix of standard normal entries.
template <class Matrix>
Matrix RandomNormal(int rows, int cols, std::mt19937_64* generator) {
  std::normal_distribution<double> normal;
  Matrix m(rows, cols);
  for (int i = 0; i < m.size(); ++i) m.data()[i] = normal(*generator);
  return m;
}

inline std::string DataPath(const std::string& relative) { return std::string(GRAIN_TEST_DATA_DIR) + "/" + relative; }

// The bytes of a file ("" when it cannot be read).
inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

inline nlohmann::json ReadJson(const std::string& path) { return nlohmann::json::parse(ReadText(path)); }

// Flips one bit of every byte of `path` in turn (bit `byte % 8`, or every bit with
// `all_bits`), calls `read` on each damaged copy, and returns a description of each copy
// that `read` took without a UserError naming the file ("" entries are not added): the
// property of a file guarded by a digest is that this returns nothing.
// `file` (a safetensors Checkpoint) with `key` set to `value` in the JSON of its metadata
// entry `entry` (an object; made when absent): what a newer grain or another tool writes.
template <class File>
File WithMetadataKey(File file, const std::string& entry, const std::string& key, const nlohmann::json& value) {
  nlohmann::json object =
      file.metadata.count(entry) ? nlohmann::json::parse(file.metadata.at(entry)) : nlohmann::json::object();
  object[key] = value;
  file.metadata[entry] = object.dump();
  return file;
}

// Each case's file, written to `stem`<k> by `write(path, file)` (as a tool would, with a valid
// digest), must be refused by `read(path)` with a UserError that names the path and holds the
// case's text.
template <class File, class Write, class Read>
void ExpectEachRefusedNamingIt(const std::vector<std::pair<File, std::string>>& cases, const std::string& stem,
                               const Write& write, const Read& read) {
  for (size_t k = 0; k < cases.size(); ++k) {
    const std::string path = stem + std::to_string(k);
    write(path, cases[k].first);
    try {
      read(path);
      ADD_FAILURE() << "accepted: " << cases[k].second;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(cases[k].second), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
}

template <class Read>
std::vector<std::string> AcceptedBitFlips(const std::string& path, const Read& read, bool all_bits = false) {
  const std::string original = ReadText(path);
  const std::string damaged = path + ".flipped";
  std::ofstream(damaged, std::ios::binary | std::ios::trunc) << original;
  std::vector<std::string> accepted;
  std::fstream file(damaged, std::ios::binary | std::ios::in | std::ios::out);
  const auto put = [&file](size_t at, char byte) {
    file.seekp(static_cast<std::streamoff>(at));
    file.put(byte);
    file.flush();
  };
  for (size_t byte = 0; byte < original.size(); ++byte) {
    const int first = all_bits ? 0 : static_cast<int>(byte % 8), last = all_bits ? 7 : first;
    for (int bit = first; bit <= last; ++bit) {
      put(byte, static_cast<char>(original[byte] ^ (1 << bit)));  // one bit flipped in place
      const std::string where = "byte " + std::to_string(byte) + " bit " + std::to_string(bit);
      try {
        read(damaged);
        accepted.push_back(where + ": accepted");
      } catch (const UserError& e) {
        if (std::string(e.what()).find(damaged) == std::string::npos) {
          accepted.push_back(where + ": refused without naming the file: " + e.what());
        }
      } catch (const std::exception& e) {
        accepted.push_back(where + ": not a UserError: " + e.what());
      }
    }
    put(byte, original[byte]);
  }
  file.close();
  std::filesystem::remove(damaged);
  return accepted;
}

// What a command printed and returned.
struct Outcome {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};

// Runs the built `grain` with `arguments` (shell words), stderr captured via `err_path`.
inline Outcome RunGrain(const std::string& arguments, const std::string& err_path) {
  const std::string command = std::string(GRAIN_EXECUTABLE) + " " + arguments + " 2>" + err_path;
  Outcome outcome;
  FILE* pipe = popen(command.c_str(), "r");
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof(buffer), pipe)) outcome.out.append(buffer, n);
  const int status = pclose(pipe);
  outcome.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(err_path);
  outcome.err.assign(std::istreambuf_iterator<char>(in), {});
  return outcome;
}

// A test fixture with a fresh folder of its own, removed after the test.
class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    directory_ =
        std::filesystem::temp_directory_path() / ("grain_test_" + std::to_string(::getpid()) + "_" +
                                                  ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(directory_);
  }
  void TearDown() override { std::filesystem::remove_all(directory_); }

  std::string Path(const std::string& name) const { return (directory_ / name).string(); }

  std::filesystem::path directory_;
};

}  // namespace grain::testing
