// The `grain` command line (CLI11): builds the app from the subcommands of
// runner/cli/commands.h, dispatches, and maps errors to exit codes: bad input of any kind ends
// with a message on stderr and exit code 2; anything else that escapes a command (a bug, or a
// library failing) with "internal error" and exit code 3, which no input should ever cause
// (docs/architecture.md, "Errors"). Exit 1 is the commands' own: failed jobs, a regression.
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "common/build_info.h"
#include "common/error.h"
#include "common/memory.h"
#include "common/parallel.h"
#include "models/gns/bf16.h"
#include "runner/cli/commands.h"

namespace grain {
namespace {

constexpr int kUserErrorExit = 2;
constexpr int kInternalErrorExit = 3;
constexpr int kMaxThreads = 1024;  // --threads's range, and OMP_NUM_THREADS's

std::string VersionText() {
  return std::string("grain ") + BuildVersion() + " (commit " + BuildCommit() + ", " + BuildType() + " build)";
}

// An empty value ('') of an option or argument that takes one is never meant: CLI11 takes it
// as given, and it would then read as "not given" (--resume '' a fresh start, --executor ''
// the local one) or as the current folder.
void RequireNoEmptyValues(const CLI::App& app) {
  for (const CLI::Option* option : app.get_options()) {
    if (option->get_items_expected_min() == 0) continue;  // a flag
    for (const std::string& value : option->results()) {
      if (value.empty()) {
        throw UserError(option->get_name() + " '': an empty value; give " +
                        (option->get_description().empty() ? std::string("one") : option->get_description()));
      }
    }
  }
  for (const CLI::App* command : app.get_subcommands()) RequireNoEmptyValues(*command);
}

// CLI11's parse error, or for an unknown command word a message naming the valid ones.
int ParseErrorExit(CLI::App& app, const CLI::ParseError& e, const std::vector<Command>& commands, int argc,
                   char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    if (word == "--threads") {
      ++i;
      continue;
    }
    if (word.empty() || word[0] == '-') continue;
    if (app.get_subcommands([&](CLI::App* c) { return c->get_name() == word; }).empty()) {
      std::string valid;
      for (const Command& c : commands) valid += (valid.empty() ? "" : ", ") + c.app->get_name();
      std::cerr << "grain: error: unknown command '" << word << "'; valid commands: " << valid << " (see grain --help)"
                << std::endl;
      return kUserErrorExit;
    }
    break;
  }
  app.exit(e);
  return kUserErrorExit;
}

int Main(int argc, char** argv) {
  CLI::App app{"grain: batch experiment runner and benchmark harness for learned granular manipulation"};
  app.set_version_flag("--version", VersionText(), "print version, git commit and build type");
  app.require_subcommand(1);
  app.fallthrough();
  int threads = 0;
  app.add_option("--threads", threads, "threads for parallel kernels (default: OMP_NUM_THREADS, else all cores)")
      ->check(CLI::Range(1, kMaxThreads));
  const std::vector<Command> commands = {AddRunCommand(&app),      AddTrainCommand(&app),   AddRolloutCommand(&app),
                                         AddEvaluateCommand(&app), AddPlanCommand(&app),    AddRenderCommand(&app),
                                         AddReportCommand(&app),   AddCompareCommand(&app), AddMetricCommand(&app),
                                         AddConfigCommand(&app),   AddJobCommand(&app),     AddStatusCommand(&app),
                                         AddCancelCommand(&app),   AddPruneCommand(&app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return ParseErrorExit(app, e, commands, argc, argv);
  }
  try {
    RequireNoEmptyValues(app);
    // The OpenMP runtime takes OMP_NUM_THREADS as it is and crashes on a huge one: hold it
    // to the range --threads has.
    if (const char* env = std::getenv("OMP_NUM_THREADS"); env != nullptr && threads == 0) {
      char* end = nullptr;
      const long n = std::strtol(env, &end, 10);
      if (end == env || (*end != '\0' && *end != ',') || n < 1 || n > kMaxThreads) {
        throw UserError(std::string("OMP_NUM_THREADS=") + env + ": give a thread count from 1 to " +
                        std::to_string(kMaxThreads) + " (or --threads N)");
      }
    }
    // grain's own variables, checked whatever the command reads of them.
    bf16::RequireValidSetting();
    CheckFitsInMemory(0, "");  // GRAIN_MEMORY_LIMIT_MB
    if (threads > 0) SetThreadCount(threads);
    for (const Command& command : commands) {
      if (!command.app->parsed()) continue;
      const int code = command.run();
      // Whatever the command printed must have reached its reader: a full device or a failed
      // pipe is an error of every command, not of those that check (issue 37).
      errno = 0;
      std::cout.flush();
      if (!std::cout || std::fflush(stdout) != 0 || std::ferror(stdout)) {
        throw UserError(std::string("standard output: cannot write (") +
                        (errno != 0 ? std::strerror(errno) : "the stream failed") + ")");
      }
      return code;
    }
  } catch (const UserError& e) {
    std::cerr << "grain: error: " << e.what() << std::endl;
    return kUserErrorExit;
  } catch (const std::filesystem::filesystem_error& e) {
    // A path the user gave that cannot be made or written (a file where a folder goes, a
    // read-only or full filesystem): name the path and the reason, not the library's call.
    std::cerr << "grain: error: " << e.path1().string() << ": " << e.code().message() << std::endl;
    return kUserErrorExit;
  } catch (const std::exception& e) {
    // Not the user's input: a resource or library failure. Say so, without a stack trace.
    std::cerr << "grain: internal error: " << e.what() << std::endl;
    return kInternalErrorExit;
  }
  return 0;
}

}  // namespace
}  // namespace grain

int main(int argc, char** argv) {
  grain::RetainFreedMemory();
  return grain::Main(argc, argv);
}
