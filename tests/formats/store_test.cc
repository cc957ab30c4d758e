#include "formats/store.h"

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>
#include <sys/wait.h>

#include "tests/test_util.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

class StoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / ("grain_store_" + std::to_string(getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }
  fs::path root_;
};

TEST(ContentHashTest, IsFnv1aOfThePartsEachEndedByAZeroByte) {
  // FNV-1a 64 of the empty input is its offset basis; of "a" followed by a zero byte,
  // ((basis ^ 'a') * prime ^ 0) * prime, computed here by hand.
  EXPECT_EQ(ContentHash({}), "cbf29ce484222325");
  const uint64_t prime = 1099511628211ull;
  const uint64_t expected = ((14695981039346656037ull ^ 'a') * prime ^ 0) * prime;
  char text[17];
  std::snprintf(text, sizeof(text), "%016llx", static_cast<unsigned long long>(expected));
  EXPECT_EQ(ContentHash({"a"}), text);
  // The terminator keeps the parts apart: ("ab", "") and ("a", "b") differ.
  EXPECT_NE(ContentHash({"ab", ""}), ContentHash({"a", "b"}));
  EXPECT_EQ(ContentHash({"x", "y"}), ContentHash({"x", "y"}));
}

TEST_F(StoreTest, AStageIsCompleteOnlyOnceItsFolderIsRenamedIntoPlaceWithItsSummary) {
  const Store store(root_.string());
  EXPECT_FALSE(store.IsComplete("train", "abc"));
  const std::string temporary = store.BeginStage("train", "abc");
  std::ofstream(fs::path(temporary) / "model.bin") << "weights";
  EXPECT_FALSE(store.IsComplete("train", "abc"));  // written, not yet complete
  store.CompleteStage("train", "abc", temporary, R"({"status": "ok"})");
  EXPECT_TRUE(store.IsComplete("train", "abc"));
  EXPECT_FALSE(fs::exists(temporary));
  EXPECT_EQ(testing::ReadText(store.StagePath("train", "abc") + "/model.bin"), "weights");
  // A forced rerun replaces the folder whole: the old artefacts do not survive.
  const std::string again = store.BeginStage("train", "abc");
  store.CompleteStage("train", "abc", again, R"({"status": "failed"})");
  EXPECT_FALSE(fs::exists(store.StagePath("train", "abc") + "/model.bin"));
  EXPECT_NE(testing::ReadText(store.StagePath("train", "abc") + "/summary.json").find("failed"), std::string::npos);
}

// BeginStage is called with the job's claim held (Claim), so every other folder of the job is
// a run that lost it: one whose process is gone, one killed but not yet reaped by its parent
// (a zombie, which kill(pid, 0) still finds), or one whose pid a live process now has.
TEST_F(StoreTest, BeginStageRemovesEveryOtherFolderOfTheJobWhateverItsPidIsNowAndKeepsOtherJobs) {
  const Store store(root_.string());
  fs::create_directories(root_ / "plan");
  const pid_t reaped = fork();
  if (reaped == 0) _exit(0);
  waitpid(reaped, nullptr, 0);
  const pid_t zombie = fork();  // exits, and is reaped only at the end of the test
  if (zombie == 0) _exit(0);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_EQ(::kill(zombie, 0), 0) << "the zombie's pid should still be found";
  const fs::path dead = root_ / "plan" / (".tmp-h-" + std::to_string(reaped));
  const fs::path killed = root_ / "plan" / (".tmp-h-" + std::to_string(zombie));
  const fs::path reused = root_ / "plan" / (".tmp-h-" + std::to_string(getppid()));
  const fs::path other_job = root_ / "plan" / (".tmp-g-" + std::to_string(reaped));
  for (const fs::path& p : {dead, killed, reused, other_job}) fs::create_directories(p);
  const auto claim = store.Claim("plan", "h", false);
  ASSERT_NE(claim, nullptr);
  const std::string mine = store.BeginStage("plan", "h");
  for (const fs::path& gone : {dead, killed, reused}) EXPECT_FALSE(fs::exists(gone)) << gone;
  EXPECT_TRUE(fs::exists(other_job));  // another job's folder is not this job's to clean
  EXPECT_TRUE(fs::is_directory(mine));
  waitpid(zombie, nullptr, 0);
}

TEST_F(StoreTest, TheNewestResumeFolderOfKilledRunsMovesWithItsLogIntoTheNextAttemptAndTheRestGo) {
  const Store store(root_.string());
  fs::create_directories(root_ / "train");
  std::vector<pid_t> dead_pids;
  for (int k = 0; k < 3; ++k) {
    const pid_t child = fork();
    if (child == 0) _exit(0);
    waitpid(child, nullptr, 0);
    dead_pids.push_back(child);
  }
  // Two killed attempts with saved states (the second newer), one without; one killed while
  // its pid is alive again (not yet reaped, or reused) whose state is the newest: taken.
  const auto attempt = [&](pid_t pid, const std::string& state, int age_seconds) {
    const fs::path folder = root_ / "train" / (".tmp-h-" + std::to_string(pid));
    fs::create_directories(folder / "resume");
    std::ofstream(folder / "resume" / "state.safetensors") << state;
    std::ofstream(folder / "job.log") << "log of " << state << "\n";
    fs::last_write_time(folder / "resume", fs::file_time_type::clock::now() - std::chrono::seconds(age_seconds));
    return folder;
  };
  const fs::path older = attempt(dead_pids[0], "step 100", 60);
  const fs::path newer = attempt(dead_pids[1], "step 200", 10);
  const fs::path bare = root_ / "train" / (".tmp-h-" + std::to_string(dead_pids[2]));
  fs::create_directories(bare);
  const fs::path live = attempt(getppid(), "step 300", 0);
  const std::string mine = store.BeginStage("train", "h");
  EXPECT_EQ(testing::ReadText(mine + "/resume/state.safetensors"), "step 300");
  EXPECT_EQ(testing::ReadText(mine + "/job.log"), "log of step 300\n");
  for (const fs::path& gone : {older, newer, bare, live}) EXPECT_FALSE(fs::exists(gone)) << gone;
  // This process's own earlier folder (a reused pid) with a state: kept, log and all.
  const fs::path own = root_ / "train" / (".tmp-g-" + std::to_string(getpid()));
  fs::create_directories(own / "resume");
  std::ofstream(own / "resume" / "state.safetensors") << "own";
  std::ofstream(own / "job.log") << "own log\n";
  const std::string again = store.BeginStage("train", "g");
  EXPECT_EQ(again, own.string());
  EXPECT_EQ(testing::ReadText(again + "/resume/state.safetensors"), "own");
  EXPECT_EQ(testing::ReadText(again + "/job.log"), "own log\n");
  EXPECT_FALSE(fs::exists(own.string() + "-aside"));
  // Without a killed attempt's state the folder starts empty.
  const std::string fresh = store.BeginStage("plan", "h");
  EXPECT_TRUE(fs::is_empty(fresh));
}

TEST_F(StoreTest, AJobsSecondsAreTheLastEndLineOfItsLog) {
  fs::create_directories(root_);
  EXPECT_TRUE(std::isnan(StoredJobSeconds(root_.string())));  // no log
  std::ofstream(root_ / "job.log") << "12:00 start\n12:01 end status failed after 3.5 s\n"
                                   << "12:02 step 1 loss 0.3 after 2 steps\n12:03 end status ok after 61.25 s\n";
  EXPECT_DOUBLE_EQ(StoredJobSeconds(root_.string()), 61.25);
  std::ofstream(root_ / "job.log") << "12:00 end status ok after soon s\n";
  EXPECT_TRUE(std::isnan(StoredJobSeconds(root_.string())));
}

}  // namespace
}  // namespace grain
