#include "formats/store.h"

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <sys/wait.h>

#include "formats/manifest.h"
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

// NIST's SHA-256 test vectors (FIPS 180-2, appendix B): "abc", the 448-bit message, and
// the empty file; and one that spans the reader's 1 MiB buffer, against sha256sum.
TEST(FileSha256Test, MatchesNistsVectorsAndSha256sum) {
  const fs::path dir = fs::temp_directory_path() / ("grain_sha_" + std::to_string(getpid()));
  fs::create_directories(dir);
  const auto digest = [&dir](const std::string& bytes) {
    const fs::path file = dir / "f";
    std::ofstream(file, std::ios::binary) << bytes;
    return FileSha256(file.string());
  };
  EXPECT_EQ(digest("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(digest("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(digest(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  std::string large(3 * (1 << 20) + 17, '\0');
  for (size_t k = 0; k < large.size(); ++k) large[k] = static_cast<char>((k * 2654435761u) >> 13);
  const std::string ours = digest(large);
  std::string theirs(64, ' ');
  FILE* pipe = popen(("sha256sum " + (dir / "f").string()).c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  ASSERT_EQ(std::fread(theirs.data(), 1, 64, pipe), 64u);
  pclose(pipe);
  EXPECT_EQ(ours, theirs);
  EXPECT_THROW(FileSha256((dir / "absent").string()), UserError);
  fs::remove_all(dir);
}

// A job is served only as its manifest says it was written: each way of damaging one of its
// outputs (deleted, cut short, replaced by another job's, one bit flipped), its summary or
// its manifest makes it damaged, with the file named; nothing else is.
TEST_F(StoreTest, AStoredJobDamagedInAnyOutputIsNotServedAndTheFileIsNamed) {
  const auto complete = [this](const std::string& hash, const std::string& weights) {
    const Store store(root_.string());
    const std::string temporary = store.BeginStage("train", hash);
    std::ofstream(fs::path(temporary) / "model.bin") << weights;
    fs::create_directories(fs::path(temporary) / "resume");
    std::ofstream(fs::path(temporary) / "resume" / "state.bin") << "state";
    store.CompleteStage("train", hash, temporary, R"({"status": "ok"})");
    return store.StagePath("train", hash);
  };
  const fs::path other = complete("0000000000000000", "Weights, a false one!!");
  struct Damage {
    std::string name, file;
    std::function<void(const fs::path&)> apply;
  };
  const std::vector<Damage> damages = {
      {"deleted", "model.bin", [](const fs::path& f) { fs::remove(f / "model.bin"); }},
      {"cut short", "model.bin", [](const fs::path& f) { fs::resize_file(f / "model.bin", 3); }},
      {"replaced by another job's", "model.bin",
       [&other](const fs::path& f) {
         fs::copy_file(other / "model.bin", f / "model.bin", fs::copy_options::overwrite_existing);
       }},
      {"a bit flipped", "model.bin",
       [](const fs::path& f) {
         std::fstream io(f / "model.bin", std::ios::in | std::ios::out | std::ios::binary);
         io.seekg(2);
         const char byte = static_cast<char>(io.get());
         io.seekp(2);
         io.put(static_cast<char>(byte ^ 0x04));
       }},
      {"a nested output deleted", "resume/state.bin", [](const fs::path& f) { fs::remove(f / "resume/state.bin"); }},
      {"summary deleted", "summary.json", [](const fs::path& f) { fs::remove(f / "summary.json"); }},
      {"summary edited", "summary.json",
       [](const fs::path& f) { std::ofstream(f / "summary.json") << R"({"status": "ok" })"; }},
      {"manifest garbled", "manifest.json", [](const fs::path& f) { std::ofstream(f / "manifest.json") << "{"; }},
  };
  for (const Damage& damage : damages) {
    const fs::path folder = complete("abc", "Weights, the real ones");
    EXPECT_EQ(Store(root_.string()).Check("train", "abc").state, StoredState::kWhole) << damage.name;
    damage.apply(folder);
    const StoredJob found = Store(root_.string()).Check("train", "abc");
    EXPECT_EQ(found.state, StoredState::kDamaged) << damage.name;
    EXPECT_NE(found.why.find(damage.file), std::string::npos) << damage.name << ": " << found.why;
    EXPECT_FALSE(Store(root_.string()).IsComplete("train", "abc")) << damage.name;
    // Set aside, not lost: the damaged folder is kept beside, and the job is absent.
    const Store store(root_.string());
    const std::string aside = store.SetAside("train", "abc");
    EXPECT_TRUE(fs::is_directory(aside)) << damage.name;
    EXPECT_NE(fs::path(aside).filename().string().find(".damaged-abc-"), std::string::npos) << aside;
    EXPECT_EQ(store.Check("train", "abc").state, StoredState::kAbsent) << damage.name;
    fs::remove_all(aside);
  }
  // Logs are appended to after the job ends (a batch task's log keeps growing): not outputs.
  const fs::path folder = complete("abc", "Weights");
  std::ofstream(folder / "job.log", std::ios::app) << "more\n";
  std::ofstream(folder / "task.log", std::ios::app) << "a scheduler's lines\n";
  EXPECT_EQ(Store(root_.string()).Check("train", "abc").state, StoredState::kWhole);
  // A folder from before manifests serves its summary only.
  fs::remove(folder / kManifestFile);
  const StoredJob legacy = Store(root_.string()).Check("train", "abc");
  EXPECT_EQ(legacy.state, StoredState::kRecordsOnly);
  EXPECT_TRUE(Store(root_.string()).IsComplete("train", "abc"));
  EXPECT_FALSE(Store(root_.string()).IsWhole("train", "abc"));
}

// A link at a job's path: to a job's folder it is that job; to nothing it is damaged, set
// aside (the link itself) and the job is absent again, so that it can be redone. A linked
// folder is never listed for pruning (what it points at is another store's).
TEST_F(StoreTest, ALinkToNothingAtAJobsPathIsSetAsideAndALinkedJobIsNotPruned) {
  const Store store(root_.string());
  const std::string temporary = store.BeginStage("train", "abcdef0123456789");
  store.CompleteStage("train", "abcdef0123456789", temporary, R"({"status": "ok"})");
  fs::create_directory_symlink(store.StagePath("train", "abcdef0123456789"),
                               store.StagePath("train", "0123456789abcdef"));
  EXPECT_EQ(Store(root_.string()).Check("train", "0123456789abcdef").state, StoredState::kWhole);
  EXPECT_EQ(store.JobFolders(), (std::vector<std::pair<std::string, std::string>>{{"train", "abcdef0123456789"}}));
  fs::create_directory_symlink(root_ / "nowhere", store.StagePath("train", "1111111111111111"));
  const StoredJob dangling = store.Check("train", "1111111111111111");
  EXPECT_EQ(dangling.state, StoredState::kDamaged);
  EXPECT_NE(dangling.why.find("a link to nothing"), std::string::npos) << dangling.why;
  store.SetAside("train", "1111111111111111");
  EXPECT_EQ(store.Check("train", "1111111111111111").state, StoredState::kAbsent);
}

// Pruned to its records, a job keeps its summary and logs, lists what it left out (sizes
// and digests of the removed files), and is served as records only.
TEST_F(StoreTest, APrunedJobListsWhatItLeftOutAndServesItsRecordsOnly) {
  const Store store(root_.string());
  const std::string temporary = store.BeginStage("train", "abcdef0123456789");
  std::ofstream(fs::path(temporary) / "model.bin") << "weights";
  std::ofstream(fs::path(temporary) / "job.log") << "log\n";
  store.CompleteStage("train", "abcdef0123456789", temporary, R"({"status": "ok"})");
  const std::string folder = store.StagePath("train", "abcdef0123456789");
  const std::string model_digest = FileSha256(folder + "/model.bin");
  EXPECT_EQ(store.JobFolders(), (std::vector<std::pair<std::string, std::string>>{{"train", "abcdef0123456789"}}));
  EXPECT_EQ(store.Prune("train", "abcdef0123456789"), 7u);
  EXPECT_FALSE(fs::exists(folder + "/model.bin"));
  EXPECT_TRUE(fs::exists(folder + "/job.log"));
  Manifest manifest;
  ASSERT_TRUE(ReadManifest(folder, &manifest));
  EXPECT_TRUE(manifest.pruned);
  ASSERT_EQ(manifest.left_out.size(), 1u);
  EXPECT_EQ(manifest.left_out[0].path, "model.bin");
  EXPECT_EQ(manifest.left_out[0].bytes, 7u);
  EXPECT_EQ(manifest.left_out[0].sha256, model_digest);
  const StoredJob found = Store(root_.string()).Check("train", "abcdef0123456789");
  EXPECT_EQ(found.state, StoredState::kRecordsOnly);
  EXPECT_NE(found.why.find("model.bin left out"), std::string::npos) << found.why;
  // Its summary is still checked: pruned is no licence to change it.
  std::ofstream(folder + "/summary.json") << R"({"status": "failed"})";
  EXPECT_EQ(Store(root_.string()).Check("train", "abcdef0123456789").state, StoredState::kDamaged);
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
