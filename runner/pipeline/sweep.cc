#include "runner/pipeline/sweep.h"

#include <functional>
#include <map>
#include <set>
#include <sstream>

#include "common/fields.h"

namespace grain {
namespace {

using config_internal::Fail;

// A copy of `base` with the value at key path `parts` replaced; `file` names the study in
// the error when a part on the way is a value.
YAML::Node WithValue(const YAML::Node& base, const std::vector<std::string>& parts, const YAML::Node& value,
                     const std::string& file) {
  YAML::Node root = YAML::Clone(base);
  std::string key;
  for (const std::string& part : parts) key += (key.empty() ? "" : ".") + part;
  // The value cloned too: a node of the sweep's own document would tie the copy's memory
  // to that whole document (yaml-cpp merges the two), and every point after it would carry
  // the merged memory of all before it, making the expansion quadratic in the points.
  SetAtKeyPath(root, parts, YAML::Clone(value), file + ": malformed sweep (axis " + key + ")");
  return root;
}

std::string StudyName(const ConfigOrigin& origin) { return origin.file.empty() ? std::string("config") : origin.file; }

std::string ValueText(const YAML::Node& value) {
  if (value.IsScalar()) return value.Scalar();
  YAML::Emitter out;
  out << YAML::Flow << value;
  return out.c_str();
}

}  // namespace

namespace {
Sweep Expand(const YAML::Node& sweep_node, const ConfigOrigin& origin);
}  // namespace

Sweep ExpandSweep(const YAML::Node& sweep_node, const ConfigOrigin& origin) {
  try {
    return Expand(sweep_node, origin);
  } catch (const YAML::Exception& e) {
    // A value of the wrong shape (a list for mode, a key under a value, ...).
    const std::string file = StudyName(origin);
    throw UserError(
        file + ": malformed sweep (" + e.msg +
        "); sweep has mode: one_at_a_time|grid, base: {model: .., train: ..} and axes: {key.path: [values]}");
  }
}

namespace {

// Reads mode, base and axes (flattening nested axis keys), then expands the points (one at a
// time around the base, or the grid), binding each strictly. Over 80 lines: the reading and
// the expansion share the error context of one sweep (origin, the axis being read), and the
// two loops are short.
// NOLINTNEXTLINE(readability-function-size): the reason above.
Sweep Expand(const YAML::Node& sweep_node, const ConfigOrigin& origin) {
  Sweep sweep;
  YAML::Node base = YAML::Node(YAML::NodeType::Map);
  std::vector<std::pair<std::string, YAML::Node>> axes;
  if (sweep_node && !sweep_node.IsNull()) {
    if (!sweep_node.IsMap()) Fail(sweep_node, "sweep", origin, "key 'sweep' expects a mapping of mode, base and axes");
    config_internal::RejectUnknownKeys(sweep_node, "sweep.", {"mode", "base", "axes", "replicates"}, origin);
    if (const YAML::Node replicates = sweep_node["replicates"]; replicates && !replicates.IsNull()) {
      int n = 0;
      if (!YAML::convert<int>::decode(replicates, n) || n < 1 || n > 1000) {
        Fail(replicates, "sweep.replicates", origin,
             "key 'sweep.replicates' must be a whole number of training seeds per point, 1 to 1000 (got '" +
                 ValueText(replicates) + "')");
      }
      sweep.replicates = n;
    }
    if (sweep_node["mode"]) {
      const std::string mode = sweep_node["mode"].as<std::string>();
      if (!EnumFromString(mode, &sweep.mode)) {
        Fail(sweep_node["mode"], "sweep.mode", origin,
             "key 'sweep.mode' must be " + EnumChoices<SweepMode>() + " (got '" + mode + "')");
      }
    }
    if (sweep_node["base"] && !sweep_node["base"].IsNull()) base = YAML::Clone(sweep_node["base"]);
    if (const YAML::Node axes_node = sweep_node["axes"]; axes_node && !axes_node.IsNull()) {
      if (!axes_node.IsMap())
        Fail(axes_node, "sweep.axes", origin, "key 'sweep.axes' expects a mapping of key: [values]");
      // Keys are paths ("model.K"), or nested mappings down to the list, as --set writes
      // them (sweep.axes.model.K=[1,2]).
      std::function<void(const YAML::Node&, const std::string&)> flatten = [&](const YAML::Node& node,
                                                                               const std::string& prefix) {
        for (const auto& entry : node) {
          const std::string key = prefix + entry.first.as<std::string>();
          if (entry.second.IsMap()) {
            flatten(entry.second, key + ".");
            continue;
          }
          if (!entry.second.IsSequence() || entry.second.size() == 0) {
            Fail(entry.second, "sweep.axes." + key, origin,
                 "key 'sweep.axes." + key + "' expects a non-empty list of values, e.g. [1, 2, 4]");
          }
          axes.emplace_back(key, entry.second);
          sweep.axis_keys.push_back(key);
        }
      };
      flatten(axes_node, "");
    }
  }
  // Binds a point, reporting problems under sweep.base (the axis values are checked here
  // too: a bad key or value names the axis).
  const auto bind = [&](const YAML::Node& node, const std::string& what) {
    try {
      return BindConfig<ModelPoint>(node, origin);
    } catch (const UserError& e) {
      throw UserError(std::string(e.what()) + " (in " + what + "; keys are paths under sweep.base)");
    }
  };
  std::map<std::string, std::pair<std::string, bool>> seen;  // config text -> the point's name, a replicate
  // A model two points share is trained once; one a replicate shares with another point
  // would leave a point with fewer replicates than asked, so it is an error.
  const auto first_time = [&](const std::string& text, const std::string& name, bool replicate) {
    const auto [at, inserted] = seen.emplace(text, std::pair{name, replicate});
    if (inserted) return true;
    if (replicate || at->second.second) {
      throw UserError(StudyName(origin) + ": sweep.replicates: " + name + " is the same model as " + at->second.first +
                      " (an axis of train.seed overlaps the replicates' seeds); drop the axis or the replicates");
    }
    return false;
  };
  const auto add = [&](const YAML::Node& node, const std::string& name, std::vector<std::string> varied,
                       const std::string& what) {
    SweepPoint point;
    point.config = bind(node, what);
    if (!first_time(ConfigToYaml(point.config), name, false)) return;
    point.name = name;
    point.replicate_of = name;
    point.axes = std::move(varied);
    const uint64_t seed = point.config.train.seed;
    sweep.points.push_back(point);
    for (int r = 1; r < sweep.replicates; ++r) {
      SweepPoint replicate = point;
      replicate.config.train.seed = seed + static_cast<uint64_t>(r);
      replicate.replicate = r;
      replicate.name = name + ",seed=" + std::to_string(replicate.config.train.seed);
      first_time(ConfigToYaml(replicate.config), replicate.name, true);
      sweep.points.push_back(std::move(replicate));
    }
  };
  add(base, "base", {}, "sweep.base");
  const auto short_name = [](const std::string& key) { return SplitKeyPath(key).back(); };
  if (sweep.mode == SweepMode::kOneAtATime) {
    for (const auto& [key, values] : axes) {
      const std::vector<std::string> parts = SplitKeyPath(key);
      for (const YAML::Node& value : values) {
        add(WithValue(base, parts, value, StudyName(origin)), short_name(key) + "=" + ValueText(value), {key},
            "sweep.axes." + key + " value " + ValueText(value));
      }
    }
  } else {
    // The grid's size is known before it is expanded: a typo (an axis of 1e4 values, or
    // four of 100) is refused at once instead of running for hours or out of memory.
    double points = 1;
    std::string sizes;
    for (const auto& [key, values] : axes) {
      points *= static_cast<double>(values.size());
      sizes += (sizes.empty() ? "" : " x ") + std::to_string(values.size()) + " (" + key + ")";
    }
    if (sweep.replicates > 1) sizes += " x " + std::to_string(sweep.replicates) + " (sweep.replicates)";
    points *= sweep.replicates;
    if (points > kMaxSweepPoints) {
      throw UserError(StudyName(origin) + ": sweep.axes: a grid of " + sizes + " is " + FormatNumber(points) +
                      " points; at most 100,000 (split the study, or sweep one axis at a time)");
    }
    std::vector<size_t> index(axes.size(), 0);
    while (!axes.empty()) {
      YAML::Node node = base;
      std::string name;
      std::vector<std::string> varied;
      for (size_t a = 0; a < axes.size(); ++a) {
        const YAML::Node value = axes[a].second[index[a]];
        node = WithValue(node, SplitKeyPath(axes[a].first), value, StudyName(origin));
        name += (a ? "," : "") + short_name(axes[a].first) + "=" + ValueText(value);
        varied.push_back(axes[a].first);
      }
      add(node, name, varied, "sweep grid point " + name);
      size_t a = 0;
      while (a < axes.size() && ++index[a] == axes[a].second.size()) index[a++] = 0;
      if (a == axes.size()) break;
    }
  }
  return sweep;
}

}  // namespace

}  // namespace grain
