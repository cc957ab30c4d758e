#pragma once
// The subcommands of `grain`: each file `runner/<name>_command(s).cc` adds its own options
// to the command line and returns what runs when it is chosen. `runner/main.cc` only
// builds the app, dispatches, and maps errors to exit codes (docs/architecture.md,
// "Errors").
#include <functional>
#include <string>
#include <vector>

namespace CLI {
class App;
}  // namespace CLI

namespace grain {

// A subcommand: its CLI11 node and what it does once the command line is parsed (the exit
// code; UserError for bad input).
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};

Command AddRunCommand(CLI::App* app);
Command AddTrainCommand(CLI::App* app);
Command AddRolloutCommand(CLI::App* app);
Command AddEvaluateCommand(CLI::App* app);
Command AddPlanCommand(CLI::App* app);
Command AddRenderCommand(CLI::App* app);
Command AddReportCommand(CLI::App* app);
Command AddCompareCommand(CLI::App* app);
Command AddMetricCommand(CLI::App* app);
Command AddConfigCommand(CLI::App* app);
Command AddJobCommand(CLI::App* app);
Command AddStatusCommand(CLI::App* app);
Command AddCancelCommand(CLI::App* app);
Command AddPruneCommand(CLI::App* app);

// --config FILE and --set KEY=VALUE..., shared by the commands that read one config.
struct ConfigFlags {
  std::string file;               // --config
  std::vector<std::string> sets;  // --set key=value, in order
};
void AddConfigFlags(CLI::App* command, ConfigFlags* flags);

}  // namespace grain
