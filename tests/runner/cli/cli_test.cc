// Runs the built `grain` executable as a user would.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/stat.h>
#include <sys/wait.h>

#include "formats/npy.h"
#include "tests/test_util.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

using testing::Outcome;

class CliTest : public testing::TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    a_ = Path("a.npy");
    b_ = Path("b.npy");
    WritePositions(a_, testing::RandomCloud(60, 1));
    WritePositions(b_, testing::RandomCloud(60, 2, {0.1, 0.2, 0.05}, {0.01, 0, 0}));
  }

  Outcome Run(const std::string& arguments) const { return testing::RunGrain(arguments, Path("stderr.txt")); }

  // Expects exit code 2, nothing on stdout, and `expected` in the message.
  void ExpectUserError(const std::string& arguments, const std::string& expected) const {
    const Outcome outcome = Run(arguments);
    EXPECT_EQ(outcome.exit_code, 2) << arguments << "\n" << outcome.err;
    EXPECT_NE(outcome.err.find(expected), std::string::npos) << arguments << "\nstderr: " << outcome.err;
    EXPECT_EQ(outcome.out, "") << arguments;
  }
  std::string a_, b_;
};

TEST_F(CliTest, SinkhornPrintsOneJsonObjectWithTheDocumentedKeys) {
  const Outcome outcome = Run("metric sinkhorn " + a_ + " " + b_ + " --threads 1");
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  const auto json = nlohmann::json::parse(outcome.out);
  for (const char* key : {"metric", "value", "n_a", "n_b", "dim", "seconds", "threads", "epsilon_steps", "blur",
                          "scaling", "p", "debias"}) {
    EXPECT_TRUE(json.contains(key)) << key;
  }
  EXPECT_EQ(json["metric"], "sinkhorn");
  EXPECT_EQ(json["n_a"], 60);
  EXPECT_EQ(json["dim"], 3);
  EXPECT_EQ(json["threads"], 1);
  EXPECT_EQ(json["blur"], 0.05);
  EXPECT_GT(json["value"].get<double>(), 0);
}

TEST_F(CliTest, FlagsReachTheSinkhornOptions) {
  const Outcome outcome = Run("metric sinkhorn " + a_ + " " + b_ + " --blur 0.01 --scaling 0.7 --p 1 --no-debias");
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  const auto json = nlohmann::json::parse(outcome.out);
  EXPECT_EQ(json["blur"], 0.01);
  EXPECT_EQ(json["scaling"], 0.7);
  EXPECT_EQ(json["p"], 1);
  EXPECT_EQ(json["debias"], false);
}

TEST_F(CliTest, W2AndChamferPrintTheirExtras) {
  Outcome outcome = Run("metric w2 " + a_ + " " + b_);
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  auto json = nlohmann::json::parse(outcome.out);
  EXPECT_NEAR(json["value"].get<double>(), std::sqrt(json["w2_squared"].get<double>()), 1e-15);
  EXPECT_NEAR(json["cost_sum"].get<double>(), 60 * json["w2_squared"].get<double>(), 1e-15);
  outcome = Run("metric chamfer " + a_ + " " + b_);
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  json = nlohmann::json::parse(outcome.out);
  EXPECT_EQ(json["metric"], "chamfer");
}

TEST_F(CliTest, W2TakesCloudsOfDifferentSizes) {
  WritePositions(Path("small.npy"), testing::RandomCloud(25, 3));
  const Outcome outcome = Run("metric w2 " + a_ + " " + Path("small.npy"));
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  const auto json = nlohmann::json::parse(outcome.out);
  EXPECT_EQ(json["n_b"], 25);
  EXPECT_GT(json["w2_squared"].get<double>(), 0);
  EXPECT_NEAR(json["value"].get<double>(), std::sqrt(json["w2_squared"].get<double>()), 1e-15);
  EXPECT_NEAR(json["cost_sum"].get<double>(), 300 * json["w2_squared"].get<double>(), 1e-13);  // lcm(60, 25)
}

TEST_F(CliTest, VersionAndHelpExitZero) {
  const Outcome version = Run("--version");
  EXPECT_EQ(version.exit_code, 0);
  EXPECT_NE(version.out.find("commit"), std::string::npos) << version.out;
  EXPECT_EQ(Run("metric --help").exit_code, 0);
  EXPECT_EQ(Run("config --help").exit_code, 0);
}

// The renderer (OSMesa, OpenCV's video stack: 200-odd libraries) is a module loaded on the
// first picture, so that a command drawing nothing starts without it (bench/README.md,
// "Start-up").
TEST_F(CliTest, TheGrainExecutableLoadsNoRendererLibraryUntilItDraws) {
  const std::string maps = Path("maps.txt");
  // The libraries mapped by a `grain` that has parsed its command line and is about to exit.
  const int code = std::system(
      ("LD_DEBUG=libs LD_DEBUG_OUTPUT=" + maps + " " + GRAIN_EXECUTABLE + " --version > /dev/null 2>&1").c_str());
  ASSERT_EQ(code, 0);
  std::string loaded;
  for (const auto& entry : fs::directory_iterator(fs::path(maps).parent_path())) {
    if (entry.path().filename().string().rfind("maps.txt", 0) == 0) loaded += testing::ReadText(entry.path().string());
  }
  ASSERT_NE(loaded.find("libstdc++"), std::string::npos) << "LD_DEBUG wrote nothing";
  for (const char* library : {"libOSMesa", "libopencv", "libLLVM", "libavcodec"}) {
    EXPECT_EQ(loaded.find(library), std::string::npos) << library << " is loaded by grain --version";
  }
}

TEST_F(CliTest, AHugeOmpNumThreadsOrAnEmptyStudyIsAnErrorNotACrashOrHoursOfDefaults) {
  const int code = std::system(("OMP_NUM_THREADS=100000 " + std::string(GRAIN_EXECUTABLE) +
                                " metric sinkhorn x.npy y.npy 2>" + Path("omp.txt") + " >/dev/null")
                                   .c_str());
  ASSERT_TRUE(WIFEXITED(code));
  EXPECT_EQ(WEXITSTATUS(code), 2);
  EXPECT_NE(testing::ReadText(Path("omp.txt")).find("OMP_NUM_THREADS=100000: give a thread count from 1 to 1024"),
            std::string::npos)
      << testing::ReadText(Path("omp.txt"));
  std::ofstream(Path("empty.yaml")) << "# nothing\n";
  const Outcome empty = Run("run " + Path("empty.yaml") + " --out " + Path("out") + " --dry-run");
  EXPECT_EQ(empty.exit_code, 2);
  EXPECT_NE(empty.err.find("the study file is empty"), std::string::npos) << empty.err;
  // A stray ',' first: yaml-cpp's LoadAll never returned on it (found by fuzz/study_fuzzer).
  std::ofstream(Path("comma.yaml")) << "# a study\n ,K in {1, 2}\n";
  const Outcome comma = Run("run " + Path("comma.yaml") + " --out " + Path("out") + " --dry-run");
  EXPECT_EQ(comma.exit_code, 2);
  EXPECT_NE(comma.err.find("comma.yaml:2: YAML syntax error"), std::string::npos) << comma.err;
  // A substep so small that its count would overflow (it became one substep of 0.01 s).
  const Outcome dt = Run("run " + std::string(GRAIN_SOURCE_DIR) + "/configs/smoke.yaml --out " + Path("out") +
                         " --dry-run --set simulator.dt=1e-300");
  EXPECT_EQ(dt.exit_code, 2);
  EXPECT_NE(dt.err.find("in substeps of simulator.dt 1e-300 s needs 1e+298 substeps per frame; at most 100000"),
            std::string::npos)
      << dt.err;
  // Sizes no memory holds, refused at once even under --dry-run (they hung, or allocated
  // until killed): counted, not sampled.
  for (const auto& [set, expected] :
       {std::pair{"dataset.per_family=100000000", "the training split: 400000002 trajectories (dataset.per_family"},
        std::pair{"scene.cup.particle_spacing=1e-7", "cup particles (scene.cup.particle_spacing 1e-07)"},
        std::pair{"simulator.frames=2147483647", "over 2147483647 simulator.frames"},
        std::pair{"simulator.dx=1e-6 --set simulator.dt=0.001", "simulator.dx 1e-06 m: its grid of"}}) {
    const auto start = std::chrono::steady_clock::now();
    const Outcome big = Run("run " + std::string(GRAIN_SOURCE_DIR) + "/configs/smoke.yaml --out " + Path("out") +
                            " --dry-run --set " + set);
    EXPECT_EQ(big.exit_code, 2) << set;
    EXPECT_NE(big.err.find(expected), std::string::npos) << big.err;
    EXPECT_NE(big.err.find("more than this machine's memory"), std::string::npos) << big.err;
    EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 10.0) << set;
  }
  // A name that would make a folder with a newline in it.
  std::ofstream(Path("newline.yaml")) << "name: \"a\\nb\"\n";
  const Outcome newline = Run("run " + Path("newline.yaml") + " --out " + Path("out") + " --dry-run");
  EXPECT_EQ(newline.exit_code, 2);
  EXPECT_NE(newline.err.find("plain folder name"), std::string::npos) << newline.err;
  EXPECT_NE(newline.err.find("a\\x0ab"), std::string::npos) << newline.err;
}

TEST_F(CliTest, BadInputsExitTwoWithAMessageNamingTheProblem) {
  std::ofstream(Path("text.npy")) << "not numpy";
  WriteNpy(Path("dim2.npy"), std::vector<double>(10, 0.0).data(), {5, 2});
  WriteNpy(Path("rank1.npy"), std::vector<double>(6, 0.0).data(), {6});
  WriteNpy(Path("empty.npy"), nullptr, {0, 3});
  std::vector<double> with_nan(9, 0.0);
  with_nan[4] = NAN;
  WriteNpy(Path("nan.npy"), with_nan.data(), {3, 3});
  WritePositions(Path("small.npy"), testing::RandomCloud(10, 3));

  const std::string ab = a_ + " " + b_;
  ExpectUserError("metric sinkhorn " + Path("missing.npy") + " " + b_, "missing.npy: no such file");
  ExpectUserError("metric sinkhorn " + Path("text.npy") + " " + b_, "text.npy: not an .npy file");
  ExpectUserError("metric sinkhorn " + a_ + " " + Path("dim2.npy"), "dim2.npy: expected a point cloud of shape [N,3]");
  ExpectUserError("metric chamfer " + Path("rank1.npy") + " " + b_, "got an array of shape [6]");
  ExpectUserError("metric sinkhorn " + Path("empty.npy") + " " + b_, "empty point cloud");
  ExpectUserError("metric sinkhorn " + a_ + " " + Path("nan.npy"), "nan.npy: point 1 has a NaN");
  ExpectUserError("metric sinkhorn " + ab + " --blur 0", "must be > 0 (got 0)");
  ExpectUserError("metric sinkhorn " + ab + " --blur -1", "must be > 0");
  ExpectUserError("metric sinkhorn " + ab + " --scaling 1.5", "must be in (0, 1)");
  ExpectUserError("metric sinkhorn " + ab + " --p 3", "one of 1, 2");
  ExpectUserError("metric sinkhorn " + ab + " --blur abc", "expects a number, got 'abc'");
  ExpectUserError("metric emd " + ab, "unknown metric 'emd'; valid metrics: sinkhorn, w2, chamfer");
  ExpectUserError("metric sinkhorn " + ab + " --set sinkhorn.blr=1", "unknown key 'sinkhorn.blr'");
  ExpectUserError("metric sinkhorn " + ab + " --threads 0", "--threads");
  ExpectUserError("metric sinkhorn " + ab + " --threads 100000", "--threads");
  ExpectUserError("metric sinkhorn " + ab + " --blur ''", "--blur '': an empty value");
  ExpectUserError("metric sinkhorn " + ab + " --config " + Path("absent.yaml"), "absent.yaml: no such file");
  // Issue 37: what is there, said as it is, never "no such file"; a FIFO is not opened (the
  // read would block until a writer came), /dev/zero not read (it never ends).
  ASSERT_EQ(mkfifo(Path("fifo.npy").c_str(), 0644), 0);
  ExpectUserError("metric sinkhorn " + Path("fifo.npy") + " " + b_, "fifo.npy: is a FIFO, not an .npy file");
  ExpectUserError("metric sinkhorn /dev/zero " + b_, "/dev/zero: is a character device, not an .npy file");
  ExpectUserError("metric sinkhorn " + Path("") + " " + b_, "is a folder, not an .npy file");
  ExpectUserError("metric sinkhorn " + ab + " --config " + Path("fifo.npy"), "is a FIFO, not a config file");
  ExpectUserError("metric sinkhorn " + ab + " --config /dev/zero", "/dev/zero: is a character device");
  ExpectUserError("frobnicate", "unknown command 'frobnicate'");

  // Files numpy can write that grain does not read.
  const auto write_header = [&](const std::string& name, const std::string& dict) {
    std::ofstream out(Path(name), std::ios::binary);
    std::string header = dict;
    while ((10 + header.size() + 1) % 64 != 0) header += ' ';
    header += '\n';
    out.write("\x93NUMPY\x01\x00", 8);
    const uint16_t size = static_cast<uint16_t>(header.size());
    out.write(reinterpret_cast<const char*>(&size), 2);
    out << header << std::string(72, '\0');
    return Path(name);
  };
  ExpectUserError("metric sinkhorn " +
                      write_header("i4.npy", "{'descr': '<i4', 'fortran_order': False, 'shape': (3, 3), }") + " " + b_,
                  "i4.npy: unsupported dtype '<i4'");
  ExpectUserError("metric sinkhorn " +
                      write_header("be.npy", "{'descr': '>f8', 'fortran_order': False, 'shape': (3, 3), }") + " " + b_,
                  "be.npy: unsupported byte order");
  ExpectUserError("metric sinkhorn " +
                      write_header("f.npy", "{'descr': '<f8', 'fortran_order': True, 'shape': (3, 3), }") + " " + b_,
                  "f.npy: Fortran-order array");
  std::vector<double> weights(60, 1.0);
  weights[7] = -1;
  WriteNpy(Path("negative.npy"), weights.data(), {60});
  WriteNpy(Path("short_weights.npy"), weights.data(), {59});
  ExpectUserError("metric sinkhorn " + ab + " --weights-a " + Path("negative.npy"), "negative.npy: weight 7 is -1");
  ExpectUserError("metric chamfer " + ab + " --weights-b " + Path("short_weights.npy"),
                  "expected weights of shape [60]");
  ExpectUserError("metric w2 " + ab + " --weights-b " + Path("short_weights.npy"), "exact W2 takes uniform weights");
}

TEST_F(CliTest, ThreadsComeFromTheFlagElseOmpNumThreads) {
  Outcome outcome = Run("metric chamfer " + a_ + " " + b_ + " --threads 2");
  EXPECT_EQ(nlohmann::json::parse(outcome.out)["threads"], 2);
  outcome = Run("--threads 1 metric chamfer " + a_ + " " + b_);
  EXPECT_EQ(nlohmann::json::parse(outcome.out)["threads"], 1);
  setenv("OMP_NUM_THREADS", "2", 1);
  outcome = Run("metric chamfer " + a_ + " " + b_);
  EXPECT_EQ(nlohmann::json::parse(outcome.out)["threads"], 2);
  setenv("OMP_NUM_THREADS", "1", 1);
  outcome = Run("metric chamfer " + a_ + " " + b_);
  EXPECT_EQ(nlohmann::json::parse(outcome.out)["threads"], 1);
}

TEST_F(CliTest, UniformWeightFilesGiveTheUnweightedValue) {
  const std::vector<double> twos(60, 2.0);
  WriteNpy(Path("wa.npy"), twos.data(), {60});
  WriteNpy(Path("wb.npy"), twos.data(), {60});
  for (const char* metric : {"sinkhorn", "chamfer"}) {
    const Outcome plain = Run(std::string("metric ") + metric + " " + a_ + " " + b_);
    const Outcome weighted = Run(std::string("metric ") + metric + " " + a_ + " " + b_ + " --weights-a " +
                                 Path("wa.npy") + " --weights-b " + Path("wb.npy"));
    ASSERT_EQ(weighted.exit_code, 0) << weighted.err;
    EXPECT_NEAR(nlohmann::json::parse(weighted.out)["value"].get<double>(),
                nlohmann::json::parse(plain.out)["value"].get<double>(), 1e-15)
        << metric;
  }
}

TEST_F(CliTest, OutputNamesTheCommitThatComputedIt) {
  const auto json = nlohmann::json::parse(Run("metric chamfer " + a_ + " " + b_).out);
  EXPECT_TRUE(json["provenance"].contains("commit"));
  EXPECT_TRUE(json["provenance"].contains("build_type"));
}

TEST_F(CliTest, ConfigCommandWritesAResolvedConfigThatMetricReads) {
  const std::string config = Path("resolved.yaml");
  ASSERT_EQ(Run("config metric --set sinkhorn.blur=0.02 -o " + config).exit_code, 0);
  const Outcome outcome = Run("metric sinkhorn " + a_ + " " + b_ + " --config " + config);
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_EQ(nlohmann::json::parse(outcome.out)["blur"], 0.02);
}

TEST_F(CliTest, GradientFileHasOneRowPerPointOfA) {
  const Outcome outcome = Run("metric sinkhorn " + a_ + " " + b_ + " --gradient " + Path("grad.npy"));
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_EQ(ReadPositions(Path("grad.npy")).rows(), 60);
}

}  // namespace
}  // namespace grain
