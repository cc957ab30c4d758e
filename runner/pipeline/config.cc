#include "runner/pipeline/config.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/error.h"
#include "common/yaml_documents.h"
#include "formats/atomic_file.h"

namespace grain {
namespace config_internal {
namespace {

size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] != b[j - 1])});
      diagonal = above;
    }
  }
  return row[b.size()];
}

}  // namespace

std::string Where(const YAML::Node& node, const std::string& key, const ConfigOrigin& origin) {
  // A key set (or created under) an override names the override.
  // The last override that set the key (or a section holding it) is the one in force.
  for (auto it = origin.overrides.rbegin(); it != origin.overrides.rend(); ++it) {
    const auto& [path, text] = *it;
    if (path == key || key.rfind(path + ".", 0) == 0) return "--set " + text + ": ";
  }
  const std::string file = origin.file.empty() ? std::string("config") : origin.file;
  const YAML::Mark mark = node.Mark();
  if (mark.is_null()) return file + ": ";
  return file + ":" + std::to_string(mark.line + 1) + ": ";
}

void Fail(const YAML::Node& node, const std::string& key, const ConfigOrigin& origin, const std::string& problem) {
  throw UserError(Where(node, key, origin) + problem);
}

std::string NodeText(const YAML::Node& node) {
  YAML::Emitter out;
  out << node;
  return out.c_str();
}

void RejectUnknownKeys(const YAML::Node& node, const std::string& prefix, const std::vector<std::string>& known,
                       const ConfigOrigin& origin) {
  std::vector<std::string> seen;
  for (const auto& entry : node) {
    if (!entry.first.IsScalar()) {
      Fail(entry.first, prefix, origin, "keys must be plain names, got " + NodeText(entry.first));
    }
    const std::string key = entry.first.as<std::string>();
    if (std::find(seen.begin(), seen.end(), key) != seen.end()) {
      Fail(entry.first, prefix + key, origin, "key '" + prefix + key + "' is given twice");
    }
    seen.push_back(key);
    if (std::find(known.begin(), known.end(), key) != known.end()) continue;
    std::string valid;
    std::string closest;
    size_t closest_distance = 3;  // suggest only near misses
    for (const std::string& candidate : known) {
      if (!valid.empty()) valid += ", ";
      valid += candidate;
      const size_t distance = EditDistance(key, candidate);
      if (distance < closest_distance) closest_distance = distance, closest = candidate;
    }
    const std::string where =
        prefix.empty() ? "at the top level" : "under '" + prefix.substr(0, prefix.size() - 1) + "'";
    std::string message = "unknown key '" + prefix + key + "'";
    if (!closest.empty()) message += " (did you mean '" + prefix + closest + "'?)";
    message += "; valid keys " + where + ": " + (valid.empty() ? "none" : valid);
    Fail(entry.first, prefix + key, origin, message);
  }
}

}  // namespace config_internal

YAML::Node LoadYamlWithOverrides(const std::string& path, const std::vector<std::string>& overrides,
                                 ConfigOrigin* origin) {
  origin->file = path;
  YAML::Node root;
  if (!path.empty()) {
    RequireReadableFile(path, "a config file (YAML)");
    if (!std::ifstream(path)) throw UserError(path + ": cannot open the config file");
    const std::string text = ReadWholeFile(path);
    const int documents = CountYamlDocuments(text);
    if (documents > 1) {
      throw UserError(path + ": holds " + std::to_string(documents) +
                      " YAML documents (separated by ---); a config is one document");
    }
    try {
      root = YAML::Load(text);
      // yaml-cpp reads some text that is not YAML (a stray ',' first) as nothing at all.
      if ((!root || root.IsNull()) && documents > 0) {
        std::istringstream lines(text);
        std::string line;
        int number = 0;
        while (std::getline(lines, line)) {
          ++number;
          const size_t first = line.find_first_not_of(" \t\r");
          if (first != std::string::npos && line[first] != '#' && line.rfind("---", 0) != 0 && line[0] != '%') break;
        }
        throw UserError(path + ":" + std::to_string(number) + ": YAML syntax error: '" + line.substr(0, 40) +
                        "' is not the start of a mapping of keys");
      }
    } catch (const YAML::Exception& e) {
      throw UserError(path + ":" + std::to_string(e.mark.line + 1) + ": YAML syntax error: " + e.msg);
    }
    if (root && !root.IsNull() && !root.IsMap()) {
      throw UserError(path + ": the config must be a mapping of keys at the top level");
    }
  }
  if (!root || root.IsNull()) root = YAML::Node(YAML::NodeType::Map);

  for (const std::string& text : overrides) {
    const size_t equals = text.find('=');
    if (equals == std::string::npos || equals == 0) {
      throw UserError("--set " + text + ": expected key=value, e.g. sinkhorn.blur=0.01");
    }
    const std::string key = text.substr(0, equals);
    YAML::Node value;
    try {
      value = YAML::Load(text.substr(equals + 1));
    } catch (const YAML::Exception& e) {
      throw UserError("--set " + text + ": the value is not valid YAML: " + e.msg);
    }
    const std::vector<std::string> parts = SplitKeyPath(key);
    for (const std::string& part : parts) {
      if (part.empty()) throw UserError("--set " + text + ": empty key part in '" + key + "'");
    }
    SetAtKeyPath(root, parts, value, "--set " + text);
    origin->overrides.emplace_back(key, text);
  }
  return root;
}

std::vector<std::string> SplitKeyPath(const std::string& key) {
  std::vector<std::string> parts;
  std::stringstream in(key);
  for (std::string part; std::getline(in, part, '.');) parts.push_back(part);
  if (!key.empty() && key.back() == '.') parts.emplace_back();  // "a." has an empty last part
  return parts;
}

void SetAtKeyPath(YAML::Node root, const std::vector<std::string>& parts, const YAML::Node& value,
                  const std::string& context) {
  GRAIN_CHECK(!parts.empty());
  YAML::Node node;
  node.reset(root);
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node child = node[parts[i]];
    if (!child.IsDefined() || child.IsNull()) {
      node[parts[i]] = YAML::Node(YAML::NodeType::Map);
      child.reset(node[parts[i]]);
    } else if (!child.IsMap()) {
      throw UserError(context + ": '" + parts[i] + "' is a value, not a section");
    }
    node.reset(child);
  }
  node[parts.back()] = value;
}

}  // namespace grain
