// `grain config {metric,study}`: a resolved config as YAML, with every default.
#include <iostream>
#include <memory>
#include <sstream>

#include <CLI/CLI.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "runner/cli/commands.h"
#include "runner/cli/metric_command.h"
#include "runner/pipeline/config.h"
#include "runner/pipeline/study_file.h"

namespace grain {

void AddConfigFlags(CLI::App* command, ConfigFlags* flags) {
  command->add_option("--config", flags->file, "YAML config file (strict: unknown keys are errors)");
  command->add_option("--set", flags->sets, "override a config key: --set sinkhorn.blur=0.01")
      ->type_name("KEY=VALUE")
      ->take_all();
}

Command AddConfigCommand(CLI::App* app) {
  struct Flags {
    std::string schema, output;
    ConfigFlags config;
  };
  auto f = std::make_shared<Flags>();
  CLI::App* config = app->add_subcommand("config", "print a resolved config as YAML");
  config->add_option("schema", f->schema, "which config: metric or study")->required();
  config->add_option("-o,--output", f->output, "write to this file instead of stdout");
  AddConfigFlags(config, &f->config);
  return {config, [f] {
            std::string text;
            if (f->schema == "metric") {
              text = ConfigToYaml(LoadConfig<MetricConfig>(f->config.file, f->config.sets));
            } else if (f->schema == "study") {
              const StudyFile file = LoadStudy(f->config.file, f->config.sets);
              text = StudyFileYaml(file);
              // How the jobs are run: not part of the study's results, but one of its sections.
              text += "executor:\n";
              std::stringstream executor(ConfigToYaml(file.executor));
              for (std::string line; std::getline(executor, line);) text += "  " + line + "\n";
            } else {
              throw UserError("unknown config schema '" + f->schema + "'; valid: metric, study");
            }
            if (f->output.empty()) {
              std::cout << text << std::flush;
              if (!std::cout) throw UserError("cannot write the config to standard output");
            } else {
              WriteFileAtomically(f->output, text);
            }
            return 0;
          }};
}

}  // namespace grain
