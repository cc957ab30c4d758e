#include "runner/pipeline/config.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "models/gns/model_config.h"
#include "planning/problem.h"
#include "runner/cli/metric_command.h"
#include "tests/test_util.h"

namespace grain {
namespace {

namespace fs = std::filesystem;

class ConfigTest : public testing::TempDirTest {
 protected:
  std::string Write(const std::string& text) {
    const std::string path = (directory_ / "config.yaml").string();
    std::ofstream(path) << text;
    return path;
  }

  // The UserError message of loading `text` with `sets`, or "" when it loads.
  std::string ErrorOf(const std::string& text, const std::vector<std::string>& sets = {}) {
    try {
      LoadConfig<MetricConfig>(Write(text), sets);
    } catch (const UserError& e) {
      return e.what();
    }
    return "";
  }
};

TEST_F(ConfigTest, DefaultsAreValidAndAnEmptyFileGivesThem) {
  std::string why;
  EXPECT_TRUE(MetricConfig{}.IsValid(&why)) << why;
  const MetricConfig config = LoadConfig<MetricConfig>(Write(""), {});
  EXPECT_EQ(config.sinkhorn.blur, SinkhornOptions{}.blur);
  EXPECT_EQ(config.sinkhorn.p, 2);
}

TEST_F(ConfigTest, ReadsEveryField) {
  const MetricConfig config =
      LoadConfig<MetricConfig>(Write("sinkhorn:\n  p: 1\n  blur: 0.01\n  scaling: 0.9\n  debias: false\n"), {});
  EXPECT_EQ(config.sinkhorn.p, 1);
  EXPECT_EQ(config.sinkhorn.blur, 0.01);
  EXPECT_EQ(config.sinkhorn.scaling, 0.9);
  EXPECT_FALSE(config.sinkhorn.debias);
}

TEST_F(ConfigTest, UnknownKeyNamesFileLineKeyAndValidKeys) {
  const std::string message = ErrorOf("sinkhorn:\n  blur: 0.05\n  blr: 0.01\n");
  EXPECT_NE(message.find("config.yaml:3:"), std::string::npos) << message;
  EXPECT_NE(message.find("unknown key 'sinkhorn.blr'"), std::string::npos) << message;
  EXPECT_NE(message.find("did you mean 'sinkhorn.blur'"), std::string::npos) << message;
  EXPECT_NE(message.find("p, blur, scaling, debias"), std::string::npos) << message;
  EXPECT_NE(ErrorOf("sinkorn: {}\n").find("valid keys at the top level: sinkhorn"), std::string::npos);
}

TEST_F(ConfigTest, WrongTypeNamesLineKeyAndExpectedType) {
  std::string message = ErrorOf("sinkhorn:\n  p: two\n");
  EXPECT_NE(message.find("config.yaml:2:"), std::string::npos) << message;
  EXPECT_NE(message.find("'sinkhorn.p' expects an integer, got 'two'"), std::string::npos) << message;
  message = ErrorOf("sinkhorn:\n  debias: maybe\n");
  EXPECT_NE(message.find("expects a boolean"), std::string::npos) << message;
  message = ErrorOf("sinkhorn: 3\n");
  EXPECT_NE(message.find("'sinkhorn' expects a mapping"), std::string::npos) << message;
  message = ErrorOf("sinkhorn:\n  blur: [1, 2]\n");
  EXPECT_NE(message.find("expects a number, got a list"), std::string::npos) << message;
}

TEST_F(ConfigTest, OutOfRangeNamesLineKeyAndRange) {
  std::string message = ErrorOf("sinkhorn:\n\n  blur: -0.5\n");
  EXPECT_NE(message.find("config.yaml:3:"), std::string::npos) << message;
  EXPECT_NE(message.find("'sinkhorn.blur' must be > 0 (got -0.5)"), std::string::npos) << message;
  message = ErrorOf("sinkhorn: {p: 3}\n");
  EXPECT_NE(message.find("must be one of 1, 2 (got 3)"), std::string::npos) << message;
  message = ErrorOf("sinkhorn: {scaling: 1}\n");
  EXPECT_NE(message.find("must be in (0, 1) (got 1)"), std::string::npos) << message;
}

TEST_F(ConfigTest, SetOverridesFileValuesAndIsNamedInErrors) {
  const MetricConfig config =
      LoadConfig<MetricConfig>(Write("sinkhorn:\n  blur: 0.05\n"), {"sinkhorn.blur=0.01", "sinkhorn.p=1"});
  EXPECT_EQ(config.sinkhorn.blur, 0.01);
  EXPECT_EQ(config.sinkhorn.p, 1);
  std::string message = ErrorOf("", {"sinkhorn.blur=0"});
  EXPECT_NE(message.find("--set sinkhorn.blur=0: key 'sinkhorn.blur' must be > 0"), std::string::npos) << message;
  message = ErrorOf("", {"sinkhorn.blurr=0.1"});
  EXPECT_NE(message.find("--set sinkhorn.blurr=0.1: unknown key"), std::string::npos) << message;
  EXPECT_NE(ErrorOf("", {"sinkhorn.blur"}).find("expected key=value"), std::string::npos);
}

TEST_F(ConfigTest, DuplicateKeysListKeysExtraDocumentsAndInfinityAreErrors) {
  EXPECT_NE(ErrorOf("sinkhorn:\n  blur: 0.1\n  blur: 0.2\n").find("'sinkhorn.blur' is given twice"), std::string::npos);
  EXPECT_NE(ErrorOf("[a, b]: 1\n").find("keys must be plain names"), std::string::npos);
  EXPECT_NE(ErrorOf("sinkhorn: {}\n---\nsinkhorn: {}\n").find("2 YAML documents"), std::string::npos);
  EXPECT_NE(ErrorOf("sinkhorn: {blur: .inf}\n").find("must be > 0 (got .inf)"), std::string::npos);
}

TEST_F(ConfigTest, TheLastOverrideOfAKeyIsTheOneNamed) {
  const std::string message = ErrorOf("", {"sinkhorn={blur: 0.1}", "sinkhorn.blur=-2"});
  EXPECT_NE(message.find("--set sinkhorn.blur=-2:"), std::string::npos) << message;
}

TEST_F(ConfigTest, WrittenConfigReadsBackToTheSameStructs) {
  MetricConfig config;
  config.sinkhorn.p = 1;
  config.sinkhorn.blur = 1.0 / 3.0;
  config.sinkhorn.scaling = 0.123456789012345;
  config.sinkhorn.debias = false;
  const std::string text = ConfigToYaml(config);
  const MetricConfig again = LoadConfig<MetricConfig>(Write(text), {});
  EXPECT_EQ(again.sinkhorn.p, config.sinkhorn.p);
  EXPECT_EQ(again.sinkhorn.blur, config.sinkhorn.blur);
  EXPECT_EQ(again.sinkhorn.scaling, config.sinkhorn.scaling);
  EXPECT_EQ(again.sinkhorn.debias, config.sinkhorn.debias);
  EXPECT_EQ(ConfigToYaml(again), text);
}

TEST_F(ConfigTest, MissingFileAndSyntaxErrorsNameTheFile) {
  EXPECT_THROW(LoadConfig<MetricConfig>((directory_ / "absent.yaml").string(), {}), UserError);
  const std::string message = ErrorOf("sinkhorn:\n  blur: [0.1\n");
  EXPECT_NE(message.find("config.yaml:"), std::string::npos) << message;
  EXPECT_NE(message.find("YAML syntax error"), std::string::npos) << message;
}

}  // namespace
}  // namespace grain

namespace grain {
namespace {

TEST(ConfigEnumTest, AnEnumFieldBindsItsNamesWritesThemBackAndAnUnknownNameListsTheValidOnes) {
  const TrainConfig read = LoadConfig<TrainConfig>("", {"loss=granular_rigid", "loss_norm=l2", "keep=best_validation"});
  EXPECT_EQ(read.loss, Loss::kGranularRigid);
  EXPECT_EQ(read.loss_norm, LossNorm::kL2);
  EXPECT_EQ(read.keep, KeepWeights::kBestValidation);
  // Written by name, so that the store's hashes of configs written as strings still hold.
  const std::string yaml = ConfigToYaml(read);
  EXPECT_NE(yaml.find("loss: granular_rigid"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("keep: best_validation"), std::string::npos) << yaml;
  EXPECT_EQ(ConfigToYaml(LoadConfig<TrainConfig>("", {"loss=granular_rigid", "loss_norm=l2", "keep=best_validation"})),
            yaml);
  try {
    LoadConfig<TrainConfig>("", {"loss_norm=l3"});
    FAIL() << "l3 accepted";
  } catch (const UserError& e) {
    EXPECT_NE(std::string(e.what()).find("key 'loss_norm' must be l1 or l2 (got 'l3')"), std::string::npos) << e.what();
  }
  EXPECT_EQ(EnumChoices<RateLimitMode>(), "repair, penalty or resample");
  RateLimitMode mode = RateLimitMode::kRepair;
  EXPECT_FALSE(EnumFromString("Repair", &mode));
  EXPECT_TRUE(EnumFromString("resample", &mode));
  EXPECT_EQ(ToString(mode), "resample");
}

}  // namespace
}  // namespace grain
