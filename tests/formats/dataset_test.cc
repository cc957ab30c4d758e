#include "formats/dataset.h"

#include <signal.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <thread>
#include <tuple>

#include <gtest/gtest.h>
#include <hdf5.h>
#include <sys/resource.h>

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

// Issue 37: a write past a file-size limit (EFBIG, as a full disk) is one named error, leaves
// neither the file nor a temporary one, and leaves no file open in the HDF5 library (one
// whose close failed to flush stayed open, and its flush at exit crashed the process).
TEST_F(DatasetTest, AWritePastAFileSizeLimitIsANamedErrorThatLeavesNoFileBehindOrOpen) {
  const std::vector<Trajectory> split = {RandomTrajectory(300, 285, 4)};  // about 1 MB
  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  const auto previous = signal(SIGXFSZ, SIG_IGN);  // the write fails instead of the process
  rlimit limit = saved;
  limit.rlim_cur = 64 * 1024;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &limit), 0);
  std::string message;
  try {
    WriteSplit(Path("cut.h5"), split);
  } catch (const UserError& e) {
    message = e.what();
  }
  setrlimit(RLIMIT_FSIZE, &saved);
  signal(SIGXFSZ, previous);
  EXPECT_NE(message.find(Path("cut.h5")), std::string::npos) << message;
  EXPECT_NE(message.find("File too large"), std::string::npos) << message;
  for (const auto& entry : std::filesystem::directory_iterator(Path(""))) {
    EXPECT_EQ(entry.path().filename().string().rfind("cut.h5", 0), std::string::npos) << entry.path() << " was left";
  }
  EXPECT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_FILE), 0) << "an HDF5 file stayed open";
  // And the next write goes through.
  WriteSplit(Path("whole.h5"), split);
  EXPECT_EQ(ReadSplit(Path("whole.h5")).front().position.back(), split.front().position.back());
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

// Refused by name where the split is read, with the valid range: what would otherwise
// train to a loss of 0 "ok" or roll out from a cup that is not there.
TEST_F(DatasetTest, ParticleTypesOtherThanSandAndRigidANonFiniteOrHugeCupPoseOrNoSandAreNamedErrors) {
  const auto refused = [&](const Trajectory& t, const std::string& expected) {
    const std::string path = Path("bad.h5");
    WriteSplit(path, {t});
    try {
      ReadSplit(path);
      ADD_FAILURE() << "accepted: " << expected;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  };
  const Trajectory good = RandomTrajectory(4, 6, 5);
  for (int type : {2, -1, 7}) {
    Trajectory t = good;
    t.particle_type[4] = type;
    refused(t, "particle_type[4] is " + std::to_string(type) + "; valid: 0 (sand) or 1 (rigid)");
  }
  Trajectory cup_only = good;
  std::fill(cup_only.particle_type.begin(), cup_only.particle_type.end(), 1);
  refused(cup_only, "holds no sand");
  for (const auto& [value, text] :
       {std::pair{std::nanf(""), "nan"}, std::pair{INFINITY, "inf"}, std::pair{1e6f, "1e+06"}}) {
    Trajectory t = good;
    t.cup_pose[2][0] = value;
    refused(t, std::string("cup_pose[2][0] (rotation) is ") + text);
  }
  Trajectory translation = good;
  translation.cup_pose[3][1] = std::nanf("");
  refused(translation, "cup_pose[3][1] (translation) is nan");
}

// Another tool's file in the same layout but of another naming, or with a gap, is not read as
// an empty (or shorter) split; a particle_type stored as floats is not truncated to integers.
TEST_F(DatasetTest, GroupsOfAnotherNamingAGapOrFloatParticleTypesAreNamedErrors) {
  const std::string script = Path("write.py");
  std::ofstream(script) << "import h5py, numpy as np, sys\n"
                           "def group(f, name, types):\n"
                           "    g = f.create_group(name)\n"
                           "    g['position'] = np.zeros((4, 3, 3), 'f4')\n"
                           "    g['particle_type'] = types\n"
                           "with h5py.File(sys.argv[1] + '/named.h5', 'w') as f:\n"
                           "    group(f, 'trajectory_0', np.zeros(3, 'i4'))\n"
                           "with h5py.File(sys.argv[1] + '/gap.h5', 'w') as f:\n"
                           "    group(f, '00000', np.zeros(3, 'i4'))\n"
                           "    group(f, '00002', np.zeros(3, 'i4'))\n"
                           "with h5py.File(sys.argv[1] + '/float.h5', 'w') as f:\n"
                           "    group(f, '00000', np.array([0.0, 0.7, 1.0], 'f4'))\n";
  ASSERT_EQ(std::system(("/usr/bin/python3 " + script + " " + Path("")).c_str()), 0);
  for (const auto& [file, expected] :
       {std::pair{"named.h5", "'trajectory_0' is not one"}, std::pair{"gap.h5", "'00002' is not one"},
        std::pair{"float.h5", "'particle_type' must hold integers"}}) {
    try {
      ReadSplit(Path(file));
      ADD_FAILURE() << "accepted: " << file;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
}

// A dataset folder's split read against its metadata: frames, counts and a scene the
// particles are in; the metadata's own dt, dim and sequence_length.
TEST_F(DatasetTest, ASplitThatContradictsItsMetadataIsANamedErrorNamingBoth) {
  DatasetMetadata metadata;
  metadata.bounds = {{{-0.1, 0.1}, {-0.1, 0.1}, {-0.1, 0.1}}};
  metadata.sequence_length = 5;
  metadata.statistics.vel_std = metadata.statistics.acc_std = {1, 1, 1};
  metadata.extra_json = R"({"trajectories": {"test": 2}})";
  const std::string folder = Path("data");
  std::filesystem::create_directories(folder);
  WriteMetadata(folder + "/metadata.json", metadata);
  WriteSplit(folder + "/test.h5", {RandomTrajectory(5, 6, 1), RandomTrajectory(6, 6, 2)});
  EXPECT_EQ(ReadDatasetSplit(folder, "test").size(), 2u);  // 5 frames, or DeepMind's 5 steps + 1
  const auto refused = [&](const std::vector<Trajectory>& split, const std::string& expected) {
    WriteSplit(folder + "/test.h5", split);
    try {
      ReadDatasetSplit(folder, "test");
      ADD_FAILURE() << "accepted: " << expected;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  };
  refused({RandomTrajectory(5, 6, 1), RandomTrajectory(300, 6, 2)}, "300 frames, but");
  refused({RandomTrajectory(5, 6, 1)}, "'trajectories.test' is 2 but");
  std::vector<Trajectory> far = {RandomTrajectory(5, 6, 1), RandomTrajectory(5, 6, 2)};
  far[1].position[3](2, 2) = 1e30f;
  refused(far, "particle 2 at frame 3 is at (");
  std::vector<Trajectory> jump = {RandomTrajectory(5, 6, 1), RandomTrajectory(5, 6, 2)};
  jump[0].position[4](3, 0) += 1000.0f;  // a cup particle 1 km away in one frame
  refused(jump, "particle 3 at frame 4");
  // Sand spilled past the container, and a cup reaching beyond it, are data (a repro study
  // spills 0.2 m past its 0.2 m wide container): taken.
  std::vector<Trajectory> spilled = {RandomTrajectory(5, 6, 1), RandomTrajectory(5, 6, 2)};
  spilled[0].position[4](1, 1) = 0.5f;
  spilled[1].cup_pose[2][1] = 0.4f;
  WriteSplit(folder + "/test.h5", spilled);
  EXPECT_NO_THROW(ReadDatasetSplit(folder, "test"));
  std::vector<Trajectory> moved = {RandomTrajectory(5, 6, 1), RandomTrajectory(5, 6, 2)};
  moved[0].cup_pose[1][1] = 5.0f;
  refused(moved, "cup_pose[1][1] (translation) is 5 m");
  for (const auto& [key, value, expected] : {std::tuple{"dt", "0", "'dt' is 0"}, std::tuple{"dim", "2", "'dim' is 2"},
                                             std::tuple{"sequence_length", "0", "'sequence_length' is 0"}}) {
    nlohmann::json text = testing::ReadJson(folder + "/metadata.json");
    text[key] = nlohmann::json::parse(value);
    std::ofstream(Path("m.json")) << text.dump();
    try {
      ReadMetadata(Path("m.json"));
      ADD_FAILURE() << "accepted: " << key;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace grain
