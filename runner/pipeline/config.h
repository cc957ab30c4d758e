#pragma once
// Strict YAML configuration bound to option structs (common/fields.h; docs/architecture.md, "Core types").
//
// An unknown key, a value of the wrong type or out of its bounds is a UserError naming the
// file and line (or the --set that gave it), the key, and the valid keys or range.
#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "common/error.h"
#include "common/fields.h"

namespace grain {

// Where the values being read came from, for messages.
struct ConfigOrigin {
  std::string file;                                            // the YAML file, or "" for defaults only
  std::vector<std::pair<std::string, std::string>> overrides;  // (key path, --set text), in
                                                               // the order applied
};

// Reads `path` ("" for an empty document) and applies overrides "a.b.c=value" (value is
// YAML, e.g. 0.01, true, [1, 2]). Throws UserError for an unreadable file, YAML syntax
// errors, or a malformed override.
YAML::Node LoadYamlWithOverrides(const std::string& path, const std::vector<std::string>& overrides,
                                 ConfigOrigin* origin);

// The parts of a dotted key path ("train.learning_rate" -> train, learning_rate).
std::vector<std::string> SplitKeyPath(const std::string& key);
// Sets `value` at the key path `parts` under the mapping `root`, in place, making the
// sections on the way. Throws UserError, its message after `context`, when a part on the
// way is a value rather than a section.
void SetAtKeyPath(YAML::Node root, const std::vector<std::string>& parts, const YAML::Node& value,
                  const std::string& context);

namespace config_internal {

// "file:line: " or "--set a.b=1: " for the node at key path `key`.
std::string Where(const YAML::Node& node, const std::string& key, const ConfigOrigin& origin);
[[noreturn]] void Fail(const YAML::Node& node, const std::string& key, const ConfigOrigin& origin,
                       const std::string& problem);
// Throws for any key of the mapping `node` not in `known`, listing the valid keys.
void RejectUnknownKeys(const YAML::Node& node, const std::string& prefix, const std::vector<std::string>& known,
                       const ConfigOrigin& origin);
std::string NodeText(const YAML::Node& node);

template <class T>
const char* TypeName() {
  if constexpr (std::is_same_v<T, bool>)
    return "a boolean (true or false)";
  else if constexpr (std::is_enum_v<T>)
    return "a name";
  else if constexpr (std::is_integral_v<T>)
    return "an integer";
  else if constexpr (std::is_floating_point_v<T>)
    return "a number";
  else
    return "a string";
}

class Reader {
 public:
  Reader(const YAML::Node& node, std::string prefix, const ConfigOrigin& origin)
      : node_(node), prefix_(std::move(prefix)), origin_(origin) {}

  template <class T>
  void Field(const char* key, T& value, const char* /*doc*/, const Bounds& bounds = Bounds::Any()) {
    known_.emplace_back(key);
    const YAML::Node child = node_[key];
    if (!child) return;  // absent: the struct's default stands
    const std::string path = prefix_ + key;
    if (!child.IsScalar()) {
      Fail(
          child, path, origin_,
          "key '" + path + "' expects " + TypeName<T>() + ", got " + (child.IsNull() ? "nothing" : "a " + Kind(child)));
    }
    if constexpr (std::is_enum_v<T>) {
      if (!EnumFromString(child.Scalar(), &value)) {
        Fail(child, path, origin_,
             "key '" + path + "' must be " + EnumChoices<T>() + " (got '" + child.Scalar() + "')");
      }
    } else {
      T parsed{};
      if (!YAML::convert<T>::decode(child, parsed)) {
        Fail(child, path, origin_, "key '" + path + "' expects " + TypeName<T>() + ", got '" + child.Scalar() + "'");
      }
      if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
        if (!bounds.Contains(static_cast<double>(parsed))) {
          Fail(child, path, origin_,
               "key '" + path + "' must be " + bounds.Describe() + " (got " + child.Scalar() + ")");
        }
      }
      value = parsed;
    }
  }

  template <class S>
  void Section(const char* key, S& section, const char* /*doc*/) {
    known_.emplace_back(key);
    const YAML::Node child = node_[key];
    if (!child) return;
    const std::string path = prefix_ + key;
    if (!child.IsMap()) {
      Fail(child, path, origin_,
           "key '" + path + "' expects a mapping of keys, got " + (child.IsNull() ? "nothing" : "a " + Kind(child)));
    }
    Reader inner(child, path + ".", origin_);
    S::Fields(section, inner);
    inner.Finish();
  }

  void Finish() const { RejectUnknownKeys(node_, prefix_, known_, origin_); }

 private:
  static std::string Kind(const YAML::Node& node) {
    return node.IsMap() ? "mapping" : node.IsSequence() ? "list" : "value";
  }
  const YAML::Node node_;
  std::string prefix_;
  const ConfigOrigin& origin_;
  std::vector<std::string> known_;
};

class Writer {
 public:
  // `hashed`: the text of a job's address, without the fields whose Hash leaves them out.
  explicit Writer(YAML::Emitter* out, bool hashed = false) : out_(*out), hashed_(hashed) {}

  template <class T>
  void Field(const char* key, const T& value, const char* doc, const Bounds& bounds = Bounds::Any()) {
    if (hashed_ && bounds.hash.omit) return;
    out_ << YAML::Key << key << YAML::Value;
    if constexpr (std::is_same_v<T, bool>) {
      out_ << YAML::TrueFalseBool << value;
    } else if constexpr (std::is_floating_point_v<T>) {
      out_ << FormatNumber(static_cast<double>(value));
    } else if constexpr (std::is_enum_v<T>) {
      out_ << ToString(value);
    } else {
      out_ << value;
    }
    out_ << YAML::Comment(doc);
  }

  template <class S>
  void Section(const char* key, const S& section, const char* doc) {
    out_ << YAML::Comment(doc) << YAML::Key << key << YAML::Value << YAML::BeginMap;
    S::Fields(section, *this);
    out_ << YAML::EndMap;
  }

 private:
  YAML::Emitter& out_;
  bool hashed_;
};

}  // namespace config_internal

// Binds `node` to the option struct T strictly, then checks T::IsValid.
template <class T>
T BindConfig(const YAML::Node& node, const ConfigOrigin& origin) {
  T config;
  if (node && !node.IsNull()) {
    if (!node.IsMap()) {
      config_internal::Fail(node, "", origin, "the config must be a mapping of keys");
    }
    config_internal::Reader reader(node, "", origin);
    T::Fields(config, reader);
    reader.Finish();
  }
  std::string why;
  if (!config.IsValid(&why)) {
    throw UserError((origin.file.empty() ? std::string("config") : origin.file) + ": " + why);
  }
  return config;
}

// Reads `path` ("" for defaults only), applies the overrides, binds and validates.
template <class T>
T LoadConfig(const std::string& path, const std::vector<std::string>& overrides) {
  ConfigOrigin origin;
  const YAML::Node node = LoadYamlWithOverrides(path, overrides, &origin);
  return BindConfig<T>(node, origin);
}

namespace config_internal {
template <class T>
std::string Yaml(const T& config, bool hashed) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  Writer writer(&out, hashed);
  T::Fields(config, writer);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}
}  // namespace config_internal

// The config as YAML that BindConfig reads back to the same struct, with each field's
// documentation as a comment.
template <class T>
std::string ConfigToYaml(const T& config) {
  return config_internal::Yaml(config, false);
}

// The text a job's address hashes of its config: ConfigToYaml without the fields whose
// declared Hash leaves them out (common/fields.h). The only place an option's part in an
// address is decided is its declaration.
template <class T>
std::string HashedConfigText(const T& config) {
  return config_internal::Yaml(config, true);
}

}  // namespace grain
