#include "formats/safetensors.h"

#include <cstdlib>
#include <fstream>
#include <random>
#include <typeinfo>

#include <gtest/gtest.h>

#include "common/error.h"
#include "tests/test_util.h"

namespace grain {
namespace {

class SafetensorsTest : public testing::TempDirTest {};

Checkpoint Example() {
  Checkpoint checkpoint;
  std::mt19937_64 generator(4);
  std::normal_distribution<float> normal;
  Tensor weight{{3, 5}, {}}, bias{{5}, {}};
  for (int i = 0; i < 15; ++i) weight.data.push_back(normal(generator));
  for (int i = 0; i < 5; ++i) bias.data.push_back(normal(generator));
  checkpoint.tensors["encoder.node.0.weight"] = weight;
  checkpoint.tensors["encoder.node.0.bias"] = bias;
  checkpoint.metadata["config"] = "K: 10\nC: 5\n";
  return checkpoint;
}

TEST_F(SafetensorsTest, RoundTripIsBitwise) {
  const Checkpoint checkpoint = Example();
  WriteSafetensors(Path("model.safetensors"), checkpoint);
  const Checkpoint back = ReadSafetensors(Path("model.safetensors"));
  ASSERT_EQ(back.tensors.size(), 2u);
  for (const auto& [name, tensor] : checkpoint.tensors) {
    EXPECT_EQ(back.tensors.at(name).shape, tensor.shape);
    EXPECT_EQ(back.tensors.at(name).data, tensor.data);  // exact float equality
  }
  EXPECT_EQ(back.metadata, checkpoint.metadata);
}

TEST_F(SafetensorsTest, PythonReadsItWithJsonAndNumpyAsTheFormatSays) {
  WriteSafetensors(Path("model.safetensors"), Example());
  const Checkpoint expected = Example();
  std::ofstream(Path("read.py")) << "import json, struct, sys, numpy as np\n"
                                    "raw = open(sys.argv[1], 'rb').read()\n"
                                    "(n,) = struct.unpack('<Q', raw[:8])\n"
                                    "h = json.loads(raw[8:8 + n])\n"
                                    "assert h['__metadata__']['config'].startswith('K: 10')\n"
                                    "w = h['encoder.node.0.weight']\n"
                                    "a, b = w['data_offsets']\n"
                                    "t = np.frombuffer(raw[8 + n + a: 8 + n + b], dtype='<f4').reshape(w['shape'])\n"
                                    "print(repr(float(t[2, 4])))\n";
  FILE* pipe = popen(("/usr/bin/python3 " + Path("read.py") + " " + Path("model.safetensors")).c_str(), "r");
  char buffer[64] = {};
  ASSERT_NE(fgets(buffer, sizeof(buffer), pipe), nullptr);
  EXPECT_EQ(pclose(pipe), 0);
  EXPECT_FLOAT_EQ(std::stof(buffer), expected.tensors.at("encoder.node.0.weight").data[14]);
}

TEST_F(SafetensorsTest, BadFilesNameTheProblem) {
  EXPECT_THROW(ReadSafetensors(Path("missing.safetensors")), UserError);
  std::ofstream(Path("text.safetensors")) << "hello, this is not a checkpoint";
  EXPECT_THROW(ReadSafetensors(Path("text.safetensors")), UserError);
}

// Header entries of every wrong shape another tool might write: each is a UserError naming
// the file (not the JSON library's own exception), and nothing is allocated for a shape the
// file cannot hold.
TEST_F(SafetensorsTest, MalformedHeaderEntriesAreErrorsNamingTheFile) {
  const std::vector<std::string> headers = {
      R"([1, 2])",
      R"({"w": 5})",
      R"({"w": {"shape": [1], "data_offsets": [0, 4]}})",
      R"({"w": {"dtype": 7, "shape": [1], "data_offsets": [0, 4]}})",
      R"({"w": {"dtype": "F32", "shape": "one", "data_offsets": [0, 4]}})",
      R"({"w": {"dtype": "F32", "shape": [-1], "data_offsets": [0, 4]}})",
      R"({"w": {"dtype": "F32", "shape": [1.5], "data_offsets": [0, 4]}})",
      R"({"w": {"dtype": "F32", "shape": [1], "data_offsets": [0]}})",
      R"({"w": {"dtype": "F32", "shape": [1], "data_offsets": ["0", "4"]}})",
      R"({"w": {"dtype": "F32", "shape": [1099511627776, 1099511627776, 16], "data_offsets": [0, 0]}})",
      R"({"__metadata__": {"config": 5}})",
      R"({"__metadata__": [1]})",
  };
  for (size_t k = 0; k < headers.size(); ++k) {
    std::string bytes(8, '\0');
    for (int i = 0; i < 8; ++i) bytes[i] = static_cast<char>((headers[k].size() >> (8 * i)) & 0xff);
    bytes += headers[k] + std::string(4, '\0');
    const std::string path = Path("bad" + std::to_string(k) + ".safetensors");
    std::ofstream(path, std::ios::binary) << bytes;
    try {
      ReadSafetensors(path);
      ADD_FAILURE() << "accepted: " << headers[k];
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << headers[k] << " threw " << typeid(e).name() << ": " << e.what();
    }
  }
}

// A header whose byte range wraps past 2^64: end - begin is 64 bytes (16 floats), but the
// range starts 64 bytes before 2^64.
TEST_F(SafetensorsTest, AByteRangeThatWrapsPastTwoToTheSixtyFourIsRefused) {
  const std::string header = R"({"w": {"dtype": "F32", "shape": [16], "data_offsets": [18446744073709551552, 0]}})";
  std::string bytes(8, '\0');
  for (int i = 0; i < 8; ++i) bytes[i] = static_cast<char>((header.size() >> (8 * i)) & 0xff);
  bytes += header + std::string(64, '\0');
  std::ofstream(Path("wrap.safetensors"), std::ios::binary) << bytes;
  try {
    ReadSafetensors(Path("wrap.safetensors"));
    FAIL() << "the wrapped range was read";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("byte range that does not fit"), std::string::npos) << e.what();
  }
}

// The digest written with every file (formats/safetensors.h): any one bit flipped anywhere
// in the file (length, header, metadata, data) is refused naming the file, or (a flip in the
// digest's own key) reads as a file without a digest, which grain's formats then refuse.
TEST_F(SafetensorsTest, EveryOneBitFlipAnywhereIsRefusedOrLosesTheDigest) {
  WriteSafetensors(Path("model.safetensors"), Example());
  const std::vector<std::string> accepted = testing::AcceptedBitFlips(
      Path("model.safetensors"),
      [](const std::string& p) {
        if (ReadSafetensors(p).digest.empty()) throw UserError(p + ": no digest");
      },
      true);
  EXPECT_TRUE(accepted.empty()) << accepted.size() << " accepted, first: " << accepted.front();
}

TEST_F(SafetensorsTest, TheDigestIsVerifiedAndAFileWithoutOneStillReads) {
  const Checkpoint checkpoint = Example();
  WriteSafetensors(Path("model.safetensors"), checkpoint);
  const Checkpoint back = ReadSafetensors(Path("model.safetensors"));
  EXPECT_EQ(back.digest, DigestOf(checkpoint));
  EXPECT_EQ(back.metadata.count("grain.digest"), 0u);
  // Another tool's file has no digest: read as it is.
  const std::string header = R"({"w": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]}})";
  std::string bytes(8, '\0');
  for (int i = 0; i < 8; ++i) bytes[i] = static_cast<char>((header.size() >> (8 * i)) & 0xff);
  bytes += header + std::string(4, '\0');
  std::ofstream(Path("plain.safetensors"), std::ios::binary) << bytes;
  EXPECT_EQ(ReadSafetensors(Path("plain.safetensors")).digest, "");
}

}  // namespace
}  // namespace grain
