#include "reports/compare.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "common/error.h"

namespace grain {
namespace {

TEST(ToleranceOfTest, AKeyCoversWholeSegmentsOnlySoKEqualsOneDoesNotCoverKEqualsTen) {
  const std::map<std::string, double> tolerances = {{"default", 0.05}, {"evaluate/K=1", 0.5}};
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K=1/test/mean_sinkhorn", tolerances), 0.5);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K=10/test/mean_sinkhorn", tolerances), 0.05);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K=1", tolerances), 0.5);
}

TEST(ToleranceOfTest, AStageKeyDoesNotCoverAModelWhoseNameItBegins) {
  // "evaluate/K" is a model named K, not every model whose name begins with K.
  const std::map<std::string, double> tolerances = {{"evaluate/K", 0.3}};
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K=1/valid/final_w2", tolerances), 0.10);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/K/valid/final_w2", tolerances), 0.3);
}

TEST(ToleranceOfTest, TheLongestMatchingKeyWinsAndATrailingSlashIsASegmentBoundary) {
  const std::map<std::string, double> tolerances = {
      {"evaluate/", 0.2}, {"evaluate/base", 0.4}, {"evaluate/base/test", 0.01}};
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/base/test/final_w2", tolerances), 0.01);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/base/valid/final_w2", tolerances), 0.4);
  EXPECT_DOUBLE_EQ(ToleranceOf("evaluate/base2/valid/final_w2", tolerances), 0.2);
  EXPECT_DOUBLE_EQ(ToleranceOf("plan/case0/seed0/sinkhorn_optimal", tolerances), 0.10);
}

// A tolerance file read strictly: what would otherwise loosen the gate without a word (a
// second value for a key, a second document, a tolerance that is no number) is refused by
// name.
TEST(ReadTolerancesTest, ADuplicateKeyASecondDocumentOrABadValueIsRefusedNamingTheFileAndKey) {
  const std::filesystem::path folder =
      std::filesystem::temp_directory_path() / ("grain_tolerances_" + std::to_string(::getpid()));
  std::filesystem::create_directories(folder);
  const auto refused = [&](const std::string& text, const std::string& expected) {
    const std::string path = (folder / "t.yaml").string();
    std::ofstream(path) << text;
    try {
      ReadTolerances(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const UserError& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  };
  refused("default: 0.5\ndefault: 0.01\n", "key 'default' is given twice");
  refused("default: 0.01\n---\ndefault: 0.5\n", "holds 2 YAML documents");
  refused("default: -1\n", "must be a finite number >= 0");
  refused("default: .inf\n", "must be a finite number >= 0");
  refused("default: [1]\n", "must be a finite number >= 0");
  refused("- 1\n", "must be a mapping");
  std::ofstream((folder / "good.yaml").string()) << "default: 0.05\nevaluate/base: 0.2\n";
  const std::map<std::string, double> good = ReadTolerances((folder / "good.yaml").string());
  EXPECT_DOUBLE_EQ(good.at("evaluate/base"), 0.2);
  try {
    ReadTolerances(folder.string());
    ADD_FAILURE() << "a folder was read";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("not a file"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(folder);
}

}  // namespace
}  // namespace grain
