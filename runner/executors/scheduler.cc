#include "runner/executors/scheduler.h"

#include <unistd.h>

#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include <sys/wait.h>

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

std::vector<std::string> Words(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> words;
  for (std::string word; in >> word;) words.push_back(word);
  return words;
}

}  // namespace grain
