#include "runner/executors/scheduler.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <thread>

#include <sys/wait.h>

#include "common/error.h"
#include "formats/atomic_file.h"

namespace grain {

std::string ShellQuote(const std::string& word) {
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// Through sh (popen), every word quoted, so no word is split or expanded.
int RunCommand(const std::vector<std::string>& argv, std::string* output, std::string* errors) {
  char errors_path[] = "/tmp/grain-scheduler-XXXXXX";
  const int fd = mkstemp(errors_path);
  if (fd >= 0) close(fd);
  std::string command;
  for (const std::string& word : argv) command += ShellQuote(word) + " ";
  command += fd >= 0 ? "2>" + ShellQuote(errors_path) : "2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return -1;
  char buffer[4096];
  output->clear();
  while (size_t n = fread(buffer, 1, sizeof(buffer), pipe)) output->append(buffer, n);
  const int status = pclose(pipe);
  *errors = fd >= 0 ? ReadWholeFile(errors_path) : "";
  if (fd >= 0) unlink(errors_path);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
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
  const int code = RunCommand(argv, &output, &errors);
  output = Trimmed(output);
  const std::string last = output.substr(output.find_last_of('\n') == std::string::npos ? 0 : output.rfind('\n') + 1);
  const std::string id = last.substr(0, last.find(id_end));
  if (code != 0 || id.empty() || !std::all_of(id.begin(), id.end(), ::isdigit)) {
    throw UserError(argv.front() + " " + script + " failed (exit " + std::to_string(code) +
                    "): " + Trimmed(errors + output));
  }
  return id;
}

std::string Scheduler::RunQuery(const std::vector<std::string>& argv, const std::string& what_runs_it) const {
  std::string output, errors;
  int code = 0;
  for (int attempt = 0; attempt < 4; ++attempt) {
    if (attempt > 0) std::this_thread::sleep_for(std::chrono::seconds(2 * attempt));
    code = RunCommand(argv, &output, &errors);
    if (code == 0) return output;
  }
  throw UserError(argv.front() + " failed (exit " + std::to_string(code) + "): " + Trimmed(errors + output) +
                  (code == 127 ? " (" + what_runs_it + ")" : ""));
}

void Scheduler::RunCancel(const std::string& command, const std::vector<std::string>& ids) const {
  std::vector<std::string> argv = {command};
  argv.insert(argv.end(), ids.begin(), ids.end());
  std::string output, errors;
  const int code = RunCommand(argv, &output, &errors);
  if (code == 0) return;
  for (const auto& [id, state] : Queue()) {
    if (std::find(ids.begin(), ids.end(), id.substr(0, id.find('_'))) != ids.end()) {
      throw UserError(command + " failed (exit " + std::to_string(code) + "): " + Trimmed(errors + output));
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
