#include "common/yaml_documents.h"

#include <sstream>

namespace grain {

int CountYamlDocuments(const std::string& text) {
  int documents = 0;
  bool content = false, ended = false;
  std::istringstream lines(text);
  std::string line;
  const auto marker = [](const std::string& l, const char* m) {
    return l.rfind(m, 0) == 0 && (l.size() == 3 || l[3] == ' ' || l[3] == '\t' || l[3] == '\r');
  };
  while (std::getline(lines, line)) {
    if (marker(line, "---")) {
      if (content || documents == 0) ++documents;
      content = false;
      ended = false;
      const size_t rest = line.find_first_not_of(" \t\r", 3);
      if (rest != std::string::npos && line[rest] != '#') content = true;
      continue;
    }
    if (marker(line, "...")) {
      ended = content || ended;
      content = false;
      continue;
    }
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#' || (line[0] == '%' && !content)) continue;
    if (!content && (documents == 0 || ended)) ++documents;
    content = true;
    ended = false;
  }
  return documents;
}

}  // namespace grain
