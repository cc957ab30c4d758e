#include "runner/executors/scheduler.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <thread>

#include <sys/wait.h>

#include "common/error.h"
#include "common/fields.h"
#include "formats/atomic_file.h"

namespace grain {

std::string ShellQuote(const std::string& word) {
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// Through sh, every word quoted, so no word is split or expanded; in a process group of its
// own, so that a command past its time is stopped with whatever it started.
int RunCommand(const std::vector<std::string>& argv, std::string* output, std::string* errors, double timeout_seconds) {
  char errors_path[] = "/tmp/grain-scheduler-XXXXXX";
  const int errors_fd = mkstemp(errors_path);
  std::string command;
  for (const std::string& word : argv) command += ShellQuote(word) + " ";
  int out[2];
  output->clear();
  errors->clear();
  if (pipe(out) != 0) {
    if (errors_fd >= 0) close(errors_fd), unlink(errors_path);
    return -1;
  }
  std::fflush(nullptr);
  const pid_t child = fork();
  if (child == 0) {
    setpgid(0, 0);
    dup2(out[1], STDOUT_FILENO);
    dup2(errors_fd >= 0 ? errors_fd : out[1], STDERR_FILENO);
    const int null = open("/dev/null", O_RDONLY);
    if (null >= 0) dup2(null, STDIN_FILENO);
    close(out[0]);
    execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  if (child < 0) {
    close(out[0]);
    if (errors_fd >= 0) close(errors_fd), unlink(errors_path);
    return -1;
  }
  setpgid(child, child);  // as the child does: whichever runs first
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_seconds);
  bool timed_out = false;
  char buffer[4096];
  for (bool open_pipe = true; open_pipe;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd wait{out[0], POLLIN, 0};
    const int ready = poll(&wait, 1, static_cast<int>(std::min<long long>(left.count(), 1000)));
    if (ready < 0 && errno != EINTR) break;
    if (ready <= 0) continue;
    const ssize_t n = read(out[0], buffer, sizeof(buffer));
    if (n > 0) {
      output->append(buffer, static_cast<size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      open_pipe = false;
    }
  }
  close(out[0]);
  int status = 0;
  if (!timed_out) {
    // The output closed; the command ends now (or has ended), within what is left of its time.
    while (waitpid(child, &status, WNOHANG) == 0) {
      if (std::chrono::steady_clock::now() >= deadline) {
        timed_out = true;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  if (timed_out) {
    kill(-child, SIGTERM);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    kill(-child, SIGKILL);
    waitpid(child, &status, 0);
  }
  if (errors_fd >= 0) {
    close(errors_fd);
    *errors = ReadWholeFile(errors_path);
    unlink(errors_path);
  }
  if (timed_out) return kTimedOut;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string CommandFailure(const std::string& command, int code, const std::string& errors, double timeout_seconds) {
  if (code == kTimedOut) {
    return command + " did not answer within " + FormatNumber(timeout_seconds) +
           " s (executor.command_timeout) and was stopped";
  }
  return command + " failed (exit " + std::to_string(code) + "): " + Excerpt(Trimmed(errors));
}

std::string Excerpt(const std::string& text) {
  constexpr size_t kShown = 600;  // a message is read on one screen
  std::string shown = text.size() <= kShown
                          ? text
                          : text.substr(0, kShown / 2) + " [... " + std::to_string(text.size() - kShown) +
                                " bytes left out ...] " + text.substr(text.size() - kShown / 2);
  // A NUL would end the message where it is read as a C string; other control bytes garble
  // the terminal; lines are joined, so that the message stays one line.
  std::string line;
  for (char c : shown) {
    if (c == '\n') {
      line += " | ";
    } else {
      line += static_cast<unsigned char>(c) < 0x20 && c != '\t' ? '?' : c;
    }
  }
  return line;
}

std::string Trimmed(std::string text) {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  return text;
}

std::string Scheduler::RunSubmit(std::vector<std::string> argv, const ExecutorConfig& config,
                                 const std::vector<std::string>& extra, const std::string& script, char id_end) const {
  for (const std::string& word : Words(config.sbatch_args)) argv.push_back(word);
  argv.insert(argv.end(), extra.begin(), extra.end());
  argv.push_back(script);
  std::string output, errors;
  // Not asked twice: a submission that timed out may have reached the controller.
  const int code = RunCommand(argv, &output, &errors, command_timeout_);
  output = Trimmed(output);
  const std::string last = output.substr(output.find_last_of('\n') == std::string::npos ? 0 : output.rfind('\n') + 1);
  const std::string id = last.substr(0, last.find(id_end));
  if (code == kTimedOut) {
    throw UserError(CommandFailure(argv.front() + " " + script, code, errors, command_timeout_) +
                    "; it may have been submitted: see the queue (`grain status`) before submitting again");
  }
  if (code != 0 || id.empty() || !std::all_of(id.begin(), id.end(), ::isdigit)) {
    throw UserError(CommandFailure(argv.front() + " " + script, code, errors + output, command_timeout_));
  }
  return id;
}

std::string Scheduler::RunQuery(const std::vector<std::string>& argv, const std::string& what_runs_it) const {
  std::string output, errors;
  int code = 0;
  for (int attempt = 0; attempt < kAttempts; ++attempt) {
    if (attempt > 0) std::this_thread::sleep_for(std::chrono::seconds(2 * attempt));
    code = RunCommand(argv, &output, &errors, command_timeout_);
    if (code == 0) return output;
  }
  throw UserError(CommandFailure(argv.front(), code, errors + output, command_timeout_) + ", " +
                  std::to_string(kAttempts) + " times" + (code == 127 ? " (" + what_runs_it + ")" : ""));
}

void Scheduler::RunCancel(const std::string& command, const std::vector<std::string>& ids) const {
  std::vector<std::string> argv = {command};
  argv.insert(argv.end(), ids.begin(), ids.end());
  std::string output, errors;
  int code = 0;
  // Cancelling twice is harmless: asked again while it times out.
  for (int attempt = 0; attempt < kAttempts; ++attempt) {
    code = RunCommand(argv, &output, &errors, command_timeout_);
    if (code != kTimedOut) break;
  }
  if (code == 0) return;
  for (const auto& [id, state] : Queue()) {
    if (std::find(ids.begin(), ids.end(), id.substr(0, id.find('_'))) != ids.end()) {
      throw UserError(CommandFailure(command, code, errors + output, command_timeout_));
    }
  }
}

void Scheduler::RequireExtraOptions(const std::vector<std::string>& words, const std::string& source) const {
  const std::vector<OwnOption> own = OwnOptions();
  const std::vector<std::string> resources = OwnResources();
  int values = 0;  // words after the last option word that takes one
  bool takes_value = false;
  std::string option_word;  // the last option word
  for (const std::string& word : words) {
    if (word.empty() || word[0] != '-') {
      if (!takes_value || ++values > MaxOptionValues()) {
        throw UserError(source + " " + word + ": not an option of " + SubmitCommand() +
                        " (it would be taken as the script); give options, e.g. " + source + "=" + ExampleOption());
      }
      if (option_word == "-l" && !resources.empty()) {
        std::istringstream list(word);
        for (std::string item; std::getline(list, item, ',');) {
          const std::string resource = item.substr(0, item.find('='));
          if (std::find(resources.begin(), resources.end(), resource) != resources.end()) {
            throw UserError(source + " -l " + word + ": grain requests " + resource +
                            " itself (from the estimates: executor.time_factor, min_minutes, max_minutes and "
                            "memory_factor); request other resources with -l");
          }
        }
      }
      continue;
    }
    const std::string name = word.substr(0, word.find('='));
    takes_value = name == word;
    option_word = name;
    values = 0;
    for (const OwnOption& option : own) {
      const bool attached = AttachedShortOptions() && option.name.size() == 2 && option.name[1] != '-' &&
                            word.size() > 2 && word.compare(0, 2, option.name) == 0;
      const bool prefix = ExpandsLongOptionPrefixes() && name.size() > 2 && name.compare(0, 2, "--") == 0 &&
                          option.name.size() > name.size() && option.name.compare(0, name.size(), name) == 0;
      if (name != option.name && !attached && !prefix) continue;
      throw UserError(source + " " + word + ": grain sets " + option.name + " itself" +
                      (prefix ? " (" + SubmitCommand() + " takes " + name + " for it)" : "") +
                      (option.instead.empty() ? " (from the stage graph)" : "; use " + option.instead));
    }
  }
}

std::vector<std::string> Words(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> words;
  for (std::string word; in >> word;) words.push_back(word);
  return words;
}

}  // namespace grain
