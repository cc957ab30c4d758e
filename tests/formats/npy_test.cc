#include "formats/npy.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <gtest/gtest.h>

#include "common/error.h"
#include "tests/test_util.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

class NpyTest : public testing::TempDirTest {
 protected:
  // Writes an .npy file with the given header dictionary and raw data bytes.
  std::string WriteRaw(const std::string& name, const std::string& dict, const std::string& data, int major = 1) {
    const std::string path = (directory_ / name).string();
    std::ofstream out(path, std::ios::binary);
    out.write("\x93NUMPY", 6);
    out.put(static_cast<char>(major));
    out.put(0);
    std::string header = dict;
    const size_t prefix = 6 + 2 + (major == 1 ? 2 : 4);
    while ((prefix + header.size() + 1) % 64 != 0) header += ' ';
    header += '\n';
    const uint32_t size = static_cast<uint32_t>(header.size());
    out.write(reinterpret_cast<const char*>(&size), major == 1 ? 2 : 4);
    out << header << data;
    return path;
  }

  std::string ErrorOf(const std::string& path) {
    try {
      ReadPositions(path);
    } catch (const UserError& e) {
      return e.what();
    }
    return "";
  }
};

std::string Bytes(const std::vector<double>& values) {
  return std::string(reinterpret_cast<const char*>(values.data()), values.size() * 8);
}

TEST_F(NpyTest, ReadsTheReferenceCloudsWrittenByNumpy) {
  const Positionsd x = ReadPositions(testing::DataPath("ot/ot_N500_x.npy"));
  EXPECT_EQ(x.rows(), 500);
  EXPECT_TRUE(x.allFinite());
}

TEST_F(NpyTest, WriteThenReadGivesTheSameValues) {
  const Positionsd points = testing::RandomCloud(123, 9);
  const std::string path = (directory_ / "cloud.npy").string();
  WritePositions(path, points);
  EXPECT_EQ(ReadPositions(path), points);
  // Only the file: no temporary left beside it.
  EXPECT_EQ(std::distance(fs::directory_iterator(directory_), fs::directory_iterator()), 1);
}

TEST_F(NpyTest, ReadsFloat32AndVersion2Headers) {
  const std::vector<float> values = {1.5f, 2.5f, -3.0f, 0.25f, 0.5f, 0.75f};
  const std::string path = WriteRaw("f4.npy", "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }",
                                    std::string(reinterpret_cast<const char*>(values.data()), 24), 2);
  const Positionsd points = ReadPositions(path);
  EXPECT_EQ(points(1, 2), 0.75);
  EXPECT_EQ(points(0, 0), 1.5);
}

TEST_F(NpyTest, AHeaderLongerThanTheFileIsTruncatedNotAllocated) {
  const std::string path = Path("long_header.npy");
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x02\x00\xff\xff\xff\xff", 12);
  out.close();
  EXPECT_NE(ErrorOf(path).find("truncated .npy header"), std::string::npos);
}

TEST_F(NpyTest, EachBadFileGivesAMessageNamingFileAndProblem) {
  const std::string good = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }";
  const std::string data = Bytes({0, 1, 2, 3, 4, 5});
  struct Case {
    std::string path, expected;
  };
  std::ofstream((directory_ / "text.npy").string()) << "x,y,z\n1,2,3\n";
  const std::vector<Case> cases = {
      {(directory_ / "missing.npy").string(), "no such file"},
      {(directory_ / "text.npy").string(), "not an .npy file"},
      {WriteRaw("i8.npy", "{'descr': '<i8', 'fortran_order': False, 'shape': (2, 3), }", data),
       "unsupported dtype '<i8'"},
      {WriteRaw("be.npy", "{'descr': '>f8', 'fortran_order': False, 'shape': (2, 3), }", data),
       "unsupported byte order"},
      {WriteRaw("fortran.npy", "{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3), }", data), "Fortran-order"},
      {WriteRaw("rank3.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (1, 2, 3), }", data),
       "shape [N,3], got an array of shape [1,2,3]"},
      {WriteRaw("dim2.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 2), }", data),
       "got an array of shape [3,2]"},
      {WriteRaw("empty.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (0, 3), }", ""), "empty point cloud"},
      {WriteRaw("nan.npy", good, Bytes({0, 1, 2, 3, NAN, 5})), "point 1 has a NaN"},
      {WriteRaw("inf.npy", good, Bytes({INFINITY, 1, 2, 3, 4, 5})), "point 0 has a NaN or infinite"},
      {WriteRaw("short.npy", good, Bytes({0, 1, 2})), "truncated data"},
      {WriteRaw("trailing.npy", good, Bytes({0, 1, 2, 3, 4, 5, 6, 7})), "trailing data"},
      {WriteRaw("negative.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (-1, 3), }", data),
       "dimension is not an integer"},
      {WriteRaw("huge.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (6148914691236517206, 3), }", data),
       "truncated data"},
  };
  for (const Case& c : cases) {
    const std::string message = ErrorOf(c.path);
    EXPECT_NE(message.find(c.path), std::string::npos) << message;
    EXPECT_NE(message.find(c.expected), std::string::npos) << c.path << ": " << message;
  }
}

// The header is the Python literal numpy writes; numpy itself (Debian's, as the independent
// judge) refuses every one of these, and so must grain, naming the file.
TEST_F(NpyTest, AHeaderThatIsNotThePythonLiteralNumpyWritesIsRefusedAsNumpyRefusesIt) {
  const std::string data = Bytes({0, 1, 2, 3, 4, 5});
  const std::vector<std::string> paths = {
      WriteRaw("junk_after.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), } junk", data),
      WriteRaw("junk_before.npy", "x {'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }", data),
      WriteRaw("no_brace.npy", "'descr': '<f8', 'fortran_order': False, 'shape': (2, 3)", data),
      WriteRaw("int_shape.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (6), }", data),
      WriteRaw("extra_key.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), 'x': 1}", data),
      WriteRaw("no_colon.npy", "{'descr' '<f8', 'fortran_order': False, 'shape': (2, 3), }", data),
      WriteRaw("bad_bool.npy", "{'descr': '<f8', 'fortran_order': Nope, 'shape': (2, 3), }", data),
      WriteRaw("open_tuple.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3, }", data),
  };
  const std::string good = WriteRaw("good.npy", "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }", data);
  EXPECT_EQ(ErrorOf(good), "");
  const std::string script = Path("verdict.py");
  std::ofstream(script) << "import numpy, sys\n"
                           "for path in sys.argv[1:]:\n"
                           "    try:\n"
                           "        numpy.load(path)\n"
                           "        print('accepted', path)\n"
                           "    except Exception:\n"
                           "        print('refused', path)\n";
  std::string command = "/usr/bin/python3 " + script + " " + good;
  for (const std::string& path : paths) command += " " + path;
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  char line[512];
  std::string verdicts;
  while (fgets(line, sizeof(line), pipe) != nullptr) verdicts += line;
  ASSERT_EQ(pclose(pipe), 0) << "python3-numpy is missing: run scripts/setup.sh";
  EXPECT_NE(verdicts.find("accepted " + good), std::string::npos) << verdicts;
  for (const std::string& path : paths) {
    EXPECT_NE(verdicts.find("refused " + path), std::string::npos) << verdicts;
    const std::string message = ErrorOf(path);
    EXPECT_NE(message.find(path), std::string::npos) << "accepted: " << path;
    EXPECT_NE(message.find("npy header"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace grain
