#include "formats/records.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

class RecordsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("grain_records_" + std::to_string(::getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_ / "out/studies/s");
    for (const char* stage : {"train/aa", "evaluate/bb", "baseline/cc", "plan/dd", "execute/ee"}) {
      fs::create_directories(root_ / "out/store" / stage);
    }
  }
  void TearDown() override { fs::remove_all(root_); }
  std::string Study() const { return (root_ / "out/studies/s").string(); }
  std::string Out() const { return (root_ / "out").string(); }
  void WriteRun(const std::string& text) const { std::ofstream(root_ / "out/studies/s/run.json") << text; }
  // The message of the UserError `read` throws, or "" when it throws none.
  template <class F>
  static std::string ErrorOf(F read) {
    try {
      read();
    } catch (const UserError& e) {
      return e.what();
    }
    return "";
  }

  fs::path root_;
};

StudyRecord Example(const std::string& out) {
  StudyRecord record;
  record.study = "s";
  record.config = "configs/s.yaml";
  record.provenance.commit = "abc";
  record.provenance.threads = 2;
  record.provenance.seed = 18446744073709551615ull;
  record.provenance.dependencies = {{"eigen", "3.4.0"}};
  record.stages.push_back({"train", 1, 0, 1, 0, 0, 2.5, {out + "/store/train/aa"}, {}});
  record.has_sweep = true;
  record.sweep_mode = "one_at_a_time";
  record.sweep_axes = {"model.K"};
  record.models.push_back({"base", {}, out + "/store/train/aa", out + "/store/evaluate/bb"});
  record.baseline = out + "/store/baseline/cc";
  record.has_planning = true;
  record.dynamics = "gns";
  record.plans.push_back({"case0/seed0", out + "/store/plan/dd", out + "/store/execute/ee"});
  return record;
}

TEST_F(RecordsTest, AStudyRecordWritesPathsRelativeToTheOutFolderAndReadsThemBackAbsolute) {
  const StudyRecord written = Example(Out());
  const std::string text = StudyRecordJson(written, Out());
  EXPECT_EQ(text.find(Out()), std::string::npos) << text;
  EXPECT_NE(text.find("\"store/evaluate/bb\""), std::string::npos) << text;
  WriteRun(text);
  const StudyRecord read = ReadStudyRecord(Study());
  EXPECT_EQ(read.schema, kStudyRecordSchema);
  EXPECT_EQ(read.study, "s");
  EXPECT_EQ(read.config, "configs/s.yaml");
  EXPECT_EQ(read.provenance.commit, "abc");
  EXPECT_EQ(read.provenance.seed, 18446744073709551615ull);
  EXPECT_EQ(read.provenance.dependencies.at("eigen"), "3.4.0");
  ASSERT_EQ(read.stages.size(), 1u);
  EXPECT_EQ(read.stages[0].paths, written.stages[0].paths);
  EXPECT_DOUBLE_EQ(read.stages[0].seconds, 2.5);
  ASSERT_EQ(read.models.size(), 1u);
  EXPECT_EQ(read.models[0].evaluate, written.models[0].evaluate);
  EXPECT_EQ(read.baseline, written.baseline);
  EXPECT_EQ(read.plans[0].execute, written.plans[0].execute);
  EXPECT_EQ(read.sweep_axes, written.sweep_axes);
}

TEST_F(RecordsTest, ASchemaOneRecordWithAbsolutePathsOfAnotherMachineIsReadFromThisOutFoldersStore) {
  // Written before issue 11 at /elsewhere/out, then moved here whole.
  WriteRun(R"({"study": "s", "config": "/elsewhere/s.yaml", "provenance": {"commit": "x", "threads": 1},
    "stages": {"evaluate": {"jobs": 1, "paths": ["/elsewhere/out/store/evaluate/bb"]}},
    "sweep": {"mode": "grid", "axes": [], "models": [{"name": "base", "axes": [],
      "train": "/elsewhere/out/store/train/aa", "evaluate": "/elsewhere/out/store/evaluate/bb"}]},
    "baseline": "/elsewhere/out/store/baseline/cc"})");
  const StudyRecord read = ReadStudyRecord(Study());
  EXPECT_EQ(read.schema, 1);
  EXPECT_EQ(fs::path(read.models[0].evaluate), fs::path(Out()) / "store/evaluate/bb");
  EXPECT_EQ(fs::path(read.stages[0].paths[0]), fs::path(Out()) / "store/evaluate/bb");
  EXPECT_EQ(fs::path(read.baseline), fs::path(Out()) / "store/baseline/cc");
  EXPECT_FALSE(read.has_planning);
}

TEST_F(RecordsTest, AMissingOrMistypedKeyIsAnErrorNamingTheFileAndTheKeyPath) {
  WriteRun(R"({"study": "s", "stages": {}, "sweep": {"axes": [], "models": [{"name": "base", "axes": []}]}})");
  std::string message = ErrorOf([&] { ReadStudyRecord(Study()); });
  EXPECT_NE(message.find("run.json"), std::string::npos) << message;
  EXPECT_NE(message.find("'sweep.models[0].train'"), std::string::npos) << message;
  WriteRun(R"({"study": 3, "stages": {}})");
  message = ErrorOf([&] { ReadStudyRecord(Study()); });
  EXPECT_NE(message.find("'study' must be a string"), std::string::npos) << message;
  WriteRun(R"([1, 2])");
  EXPECT_NE(ErrorOf([&] { ReadStudyRecord(Study()); }).find("must be an object"), std::string::npos);
  WriteRun("{\"study\": ");
  EXPECT_NE(ErrorOf([&] { ReadStudyRecord(Study()); }).find("not valid JSON"), std::string::npos);
}

TEST_F(RecordsTest, ARecordOfANewerSchemaIsRefusedWithTheVersionsThisGrainReads) {
  WriteRun(R"({"schema": 99, "study": "s", "stages": {}})");
  const std::string message = ErrorOf([&] { ReadStudyRecord(Study()); });
  EXPECT_NE(message.find("'schema' is 99"), std::string::npos) << message;
  EXPECT_NE(message.find("1 to " + std::to_string(kStudyRecordSchema)), std::string::npos) << message;
  EXPECT_NE(ErrorOf([&] { ReadStudyRecord(Out()); }).find("not a study folder"), std::string::npos);
}

// A record names job folders of its out folder's store; a path that leaves it is refused by
// its key instead of being read (or reported as a missing result).
TEST_F(RecordsTest, ARecordPathThatLeavesTheOutFoldersStoreIsRefusedNamingTheKey) {
  for (const auto& [path, key] :
       {std::pair{"../../etc", "stages.evaluate.paths"}, std::pair{"/etc", "stages.evaluate.paths"},
        std::pair{"store/../../x", "stages.evaluate.paths"}, std::pair{"studies/s", "stages.evaluate.paths"}}) {
    WriteRun(std::string(R"({"schema": 2, "study": "s", "stages": {"evaluate": {"jobs": 1, "paths": [")") + path +
             R"("]}}})");
    const std::string message = ErrorOf([&] { ReadStudyRecord(Study()); });
    EXPECT_NE(message.find("key '" + std::string(key) + "' is " + path), std::string::npos) << path << ": " << message;
  }
  WriteRun(R"({"schema": 2, "study": "s", "stages": {}, "sweep": {"axes": [], "models": [{"name": "b", "axes": [],
    "train": "store/train/aa", "evaluate": "/etc/passwd"}]}})");
  EXPECT_NE(ErrorOf([&] { ReadStudyRecord(Study()); }).find("'sweep.models.evaluate' is /etc/passwd"),
            std::string::npos);
  // A schema 1 record's absolute store paths are still read (moved whole, or where they are).
  WriteRun(R"({"study": "s", "stages": {"evaluate": {"jobs": 1, "paths": ["/elsewhere/out/store/evaluate/bb"]}}})");
  EXPECT_EQ(ErrorOf([&] { ReadStudyRecord(Study()); }), "");
}

TEST_F(RecordsTest, AProvenanceOfANewerStoreSchemaIsRefused) {
  WriteRun(R"({"schema": 2, "study": "s", "stages": {}, "provenance": {"schema_version": 99}})");
  const std::string message = ErrorOf([&] { ReadStudyRecord(Study()); });
  EXPECT_NE(message.find("'provenance.schema_version' must be a store schema from 0 to"), std::string::npos) << message;
}

TEST_F(RecordsTest, ASummaryHeaderNeedsStageAndAStatusOfOkOrFailed) {
  const std::string path = (root_ / "summary.json").string();
  std::ofstream(path) << R"({"stage": "train", "status": "failed", "reason": "diverged"})";
  const SummaryHeader header = ReadSummaryHeader(path);
  EXPECT_EQ(header.stage, "train");
  EXPECT_FALSE(header.ok());
  EXPECT_EQ(header.reason, "diverged");
  std::ofstream(path) << R"({"stage": "train", "status": "done"})";
  EXPECT_NE(ErrorOf([&] { ReadSummaryHeader(path); }).find("valid: ok or failed"), std::string::npos);
  std::ofstream(path) << R"({"status": "ok"})";
  EXPECT_NE(ErrorOf([&] { ReadSummaryHeader(path); }).find("'stage' is missing"), std::string::npos);
}

}  // namespace
}  // namespace grain
