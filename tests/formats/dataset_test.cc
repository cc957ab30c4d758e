#include "formats/dataset.h"

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <random>
#include <thread>

#include <gtest/gtest.h>

#include "common/error.h"
#include "tests/test_util.h"

namespace grain {
namespace {

class DatasetTest : public testing::TempDirTest {};

Trajectory RandomTrajectory(int frames, int particles, uint64_t seed) {
  std::mt19937_64 generator(seed);
  std::normal_distribution<float> step(0.0f, 0.001f);
  Trajectory trajectory;
  Positionsf position = Positionsf::Random(particles, 3) * 0.05f;
  for (int t = 0; t < frames; ++t) {
    for (int i = 0; i < particles; ++i) {
      for (int d = 0; d < 3; ++d) position(i, d) += step(generator);
    }
    trajectory.position.push_back(position);
    trajectory.cup_pose.push_back({0.01f * t, -0.001f * t});
  }
  for (int i = 0; i < particles; ++i) trajectory.particle_type.push_back(i % 3 == 0);
  return trajectory;
}

TEST_F(DatasetTest, WrittenSplitReadsBackIdentically) {
  const std::vector<Trajectory> split = {RandomTrajectory(7, 11, 1), RandomTrajectory(5, 4, 2)};
  WriteSplit(Path("train.h5"), split);
  const std::vector<Trajectory> back = ReadSplit(Path("train.h5"));
  ASSERT_EQ(back.size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    ASSERT_EQ(back[k].position.size(), split[k].position.size());
    for (size_t t = 0; t < split[k].position.size(); ++t) EXPECT_EQ(back[k].position[t], split[k].position[t]);
    EXPECT_EQ(back[k].particle_type, split[k].particle_type);
    EXPECT_EQ(back[k].cup_pose, split[k].cup_pose);
  }
}

TEST_F(DatasetTest, H5pyReadsTheLagrangeBenchLayout) {
  // An independent reader: Debian's h5py, as Python users would open the file.
  if (std::system("/usr/bin/python3 -c 'import h5py' 2>/dev/null") != 0) {
    FAIL() << "python3-h5py is missing: run scripts/setup.sh";
  }
  WriteSplit(Path("valid.h5"), {RandomTrajectory(6, 9, 3)});
  const std::string script = Path("check.py");
  std::ofstream(script) << "import h5py, sys\n"
                           "f = h5py.File(sys.argv[1], 'r')\n"
                           "g = f['00000']\n"
                           "assert g['position'].shape == (6, 9, 3) and g['position'].dtype == 'float32'\n"
                           "assert g['particle_type'].shape == (9,) and list(g['particle_type'][:4]) == [1, 0, 0, 1]\n"
                           "assert g['cup_pose'].shape == (6, 2)\n"
                           "print('ok')\n";
  EXPECT_EQ(std::system(("/usr/bin/python3 " + script + " " + Path("valid.h5")).c_str()), 0);
}

TEST_F(DatasetTest, StatisticsEqualDirectSumsOverEveryParticleAndFrame) {
  const std::vector<Trajectory> split = {RandomTrajectory(9, 13, 4), RandomTrajectory(6, 5, 5)};
  const MotionStatistics statistics = ComputeMotionStatistics(split);
  std::vector<Eigen::Vector3d> velocities, accelerations;
  for (const Trajectory& trajectory : split) {
    const auto& p = trajectory.position;
    for (size_t t = 1; t < p.size(); ++t) {
      for (Eigen::Index i = 0; i < p[t].rows(); ++i) {
        velocities.push_back((p[t].row(i) - p[t - 1].row(i)).cast<double>().transpose());
        if (t + 1 < p.size()) {
          accelerations.push_back((p[t + 1].row(i) - 2 * p[t].row(i) + p[t - 1].row(i)).cast<double>().transpose());
        }
      }
    }
  }
  const auto mean_std = [](const std::vector<Eigen::Vector3d>& values, Eigen::Vector3d* mean, Eigen::Vector3d* std) {
    *mean = Eigen::Vector3d::Zero();
    for (const auto& v : values) *mean += v;
    *mean /= values.size();
    *std = Eigen::Vector3d::Zero();
    for (const auto& v : values) *std += (v - *mean).cwiseAbs2();
    *std = (*std / values.size()).cwiseSqrt();
  };
  Eigen::Vector3d mean, std;
  mean_std(velocities, &mean, &std);
  EXPECT_LT((statistics.vel_mean - mean).norm(), 1e-12);
  EXPECT_LT((statistics.vel_std - std).norm(), 1e-9 * std.norm());
  mean_std(accelerations, &mean, &std);
  EXPECT_LT((statistics.acc_mean - mean).norm(), 1e-12);
  EXPECT_LT((statistics.acc_std - std).norm(), 1e-9 * std.norm());
}

TEST_F(DatasetTest, MetadataRoundTripsAndBadFilesNameTheProblem) {
  DatasetMetadata metadata;
  metadata.bounds = {{{0, 0.1}, {0, 0.2}, {0, 0.4}}};
  metadata.sequence_length = 300;
  metadata.statistics.vel_std = {1e-3, 2e-3, 3e-3};
  metadata.statistics.acc_std = {1e-4, 2e-4, 3e-4};
  metadata.extra_json = R"({"particles": 1930})";
  WriteMetadata(Path("metadata.json"), metadata);
  const DatasetMetadata back = ReadMetadata(Path("metadata.json"));
  EXPECT_EQ(back.bounds, metadata.bounds);
  EXPECT_EQ(back.sequence_length, 300);
  EXPECT_EQ(back.statistics.vel_std, metadata.statistics.vel_std);
  std::ofstream(Path("broken.json")) << "{\"bounds\": 1}";
  EXPECT_THROW(ReadMetadata(Path("broken.json")), UserError);
  std::ofstream(Path("text.h5")) << "not hdf5";
  EXPECT_THROW(ReadSplit(Path("text.h5")), UserError);
  EXPECT_THROW(ReadSplit(Path("missing.h5")), UserError);
}

// What a user's file can hold that the model cannot take is refused where it is read.
TEST_F(DatasetTest, AZeroStdANonFiniteCoordinateOrAnEmptyTrajectoryIsAnErrorNamingTheFile) {
  DatasetMetadata metadata;
  metadata.bounds = {{{0, 0.1}, {0, 0.2}, {0, 0.4}}};
  metadata.statistics.vel_std = {1e-3, 0, 3e-3};  // would divide by zero
  metadata.statistics.acc_std = {1e-4, 2e-4, 3e-4};
  WriteMetadata(Path("zero.json"), metadata);
  try {
    ReadMetadata(Path("zero.json"));
    FAIL() << "a zero std was accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("'vel_std' must hold standard deviations > 0"), std::string::npos) << e.what();
  }
  DatasetMetadata reversed;
  reversed.bounds = {{{0, 0.1}, {0.2, 0}, {0, 0.4}}};
  reversed.default_connectivity_radius = 0.015;
  reversed.statistics.vel_std = reversed.statistics.acc_std = {1, 1, 1};
  WriteMetadata(Path("reversed.json"), reversed);
  try {
    ReadMetadata(Path("reversed.json"));
    FAIL() << "reversed bounds were accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("'bounds' axis 1 is [0.2, 0]"), std::string::npos) << e.what();
  }
  Trajectory t;
  t.particle_type = {0, 1};
  for (int frame = 0; frame < 3; ++frame) {
    t.position.push_back(Positionsf::Zero(2, 3));
    t.cup_pose.push_back({0, 0});
  }
  t.position[2](1, 2) = std::nanf("");
  WriteSplit(Path("nan.h5"), {t});
  try {
    ReadSplit(Path("nan.h5"));
    FAIL() << "a NaN coordinate was accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("non-finite value (nan) at frame 2, particle 1"), std::string::npos)
        << e.what();
  }
  Trajectory empty;
  WriteSplit(Path("empty.h5"), {empty});
  EXPECT_THROW(ReadSplit(Path("empty.h5")), UserError);
}

// HDF5 files cut short or whose shapes say more than they hold: one line naming the file,
// nothing of HDF5's own error stack on stderr, and no allocation of what the shape claims.
TEST_F(DatasetTest, ASplitCutShortOrClaimingMoreThanItHoldsIsOneNamedErrorBeforeAnyAllocation) {
  WriteSplit(Path("whole.h5"), {RandomTrajectory(40, 50, 4)});
  const std::string whole = [&] {
    std::ifstream in(Path("whole.h5"), std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  std::ofstream(Path("cut.h5"), std::ios::binary) << whole.substr(0, whole.size() / 2);
  // Written by h5py without data: a shape of 6e12 values, no storage allocated.
  const std::string script = Path("claim.py");
  std::ofstream(script) << "import h5py, sys\n"
                           "f = h5py.File(sys.argv[1], 'w')\n"
                           "g = f.create_group('00000')\n"
                           "g.create_dataset('position', shape=(1000000, 2000000, 3), dtype='float32')\n"
                           "g.create_dataset('particle_type', shape=(2000000,), dtype='int32')\n";
  ASSERT_EQ(std::system(("/usr/bin/python3 " + script + " " + Path("claim.h5")).c_str()), 0)
      << "python3-h5py is missing: run scripts/setup.sh";
  std::ofstream(script) << "import h5py, sys\n"
                           "f = h5py.File(sys.argv[1], 'w')\n"
                           "g = f.create_group('00000')\n"
                           "g.create_dataset('position', shape=(2, 3, 3), dtype='float32')\n"
                           "g.create_dataset('particle_type', shape=(3,), dtype='int32')\n";
  ASSERT_EQ(std::system(("/usr/bin/python3 " + script + " " + Path("unwritten.h5")).c_str()), 0);
  for (const auto& [name, expected] :
       {std::pair{"cut.h5", "cannot"}, std::pair{"claim.h5", "needs"}, std::pair{"unwritten.h5", "fewer bytes"}}) {
    ::testing::internal::CaptureStderr();
    std::string message;
    // On a thread of its own, as the executor's jobs read (HDF5 keeps its error printing
    // per thread).
    std::thread([&] {
      try {
        ReadSplit(Path(name));
      } catch (const UserError& e) {
        message = e.what();
      }
    }).join();
    const std::string printed = ::testing::internal::GetCapturedStderr();
    EXPECT_NE(message.find(Path(name)), std::string::npos) << name << ": " << message;
    EXPECT_NE(message.find(expected), std::string::npos) << name << ": " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_EQ(printed, "") << name;
  }
}

// A file on which Debian's libhdf5 itself crashes (found by fuzz/split_fuzzer: a SEGV in
// H5Lexists on a corrupted local heap): read first in a child process, it is a named error
// and this process goes on.
TEST_F(DatasetTest, AFileThatCrashesTheHdf5LibraryIsANamedErrorAndTheReaderLivesOn) {
  const std::string corrupt = testing::DataPath("hdf5/corrupt_heap.h5");
  try {
    ReadSplit(corrupt);
    FAIL() << "the corrupt file was read";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find(corrupt + ": the HDF5 library crashed reading it"), std::string::npos)
        << e.what();
  }
  WriteSplit(Path("after.h5"), {RandomTrajectory(3, 4, 5)});
  EXPECT_EQ(ReadSplit(Path("after.h5")).size(), 1u);
}

}  // namespace
}  // namespace grain
