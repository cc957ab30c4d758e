#include "runner/pipeline/study_file.h"

#include <sstream>

#include "common/error.h"
#include "runner/pipeline/config.h"

namespace grain {

namespace {
struct ExecutorFile {
  ExecutorConfig executor;
  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Section("executor", self.executor, "how the jobs are run");
  }
};

struct PlanningFile {
  PlanningSection planning;
  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }
  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Section("planning", self.planning, "planning");
  }
};
}  // namespace

StudyFile LoadStudy(const std::string& path, const std::vector<std::string>& sets) {
  // The sweep is read apart from the rest (its axes are key paths, not fixed fields).
  ConfigOrigin origin;
  YAML::Node root = LoadYamlWithOverrides(path, sets, &origin);
  if (!path.empty() && root.size() == 0) {
    // Every default is a study nobody asked for (hours of work): say so instead.
    throw UserError(path +
                    ": the study file is empty; a study names at least its name and sections (see "
                    "configs/smoke.yaml, or `grain config study` for every key)");
  }
  StudyFile file;
  file.has_sweep = root["sweep"].IsDefined();
  if (file.has_sweep) file.sweep_node = YAML::Clone(root["sweep"]);
  root.remove("sweep");
  // The planning section needs the planning module's structs; read it apart too.
  file.has_planning = root["planning"].IsDefined();
  if (file.has_planning) {
    // Bound under its own key, so that messages name planning.<key>.
    YAML::Node only(YAML::NodeType::Map);
    only["planning"] = root["planning"];
    file.planning = BindConfig<PlanningFile>(only, origin).planning;
    root.remove("planning");
  }
  if (root["executor"].IsDefined()) {
    YAML::Node only(YAML::NodeType::Map);
    only["executor"] = root["executor"];
    file.executor = BindConfig<ExecutorFile>(only, origin).executor;
    root.remove("executor");
  }
  file.study = BindConfig<StudyConfig>(root, origin);
  file.sweep = ExpandSweep(file.sweep_node, origin);
  if (file.has_planning && file.planning.dynamics == PlanningDynamics::kGns && !file.has_sweep) {
    throw UserError(path +
                    ": planning.dynamics gns plans with the sweep's base model, and the study has no sweep "
                    "(add one, or plan with dynamics: mpm)");
  }
  if (file.has_planning && file.planning.problem.horizon > file.study.simulator.frames &&
      file.planning.dynamics == PlanningDynamics::kGns) {
    // The GNS can roll out longer than it was trained on, but the paper plans over the
    // training horizon; say so rather than guess.
    throw UserError(path + ": planning.problem.horizon " + std::to_string(file.planning.problem.horizon) +
                    " is longer than simulator.frames " + std::to_string(file.study.simulator.frames));
  }
  return file;
}

std::string StudyFileYaml(const StudyFile& file) {
  std::string text = ConfigToYaml(file.study);
  if (file.has_sweep) {
    YAML::Emitter out;
    out << YAML::BeginMap << YAML::Key << "sweep" << YAML::Value << file.sweep_node << YAML::EndMap;
    text += std::string(out.c_str()) + "\n# sweep points (" + ToString(file.sweep.mode) + "):";
    for (const SweepPoint& point : file.sweep.points) text += " " + point.name;
    text += "\n";
  }
  if (file.has_planning) {
    text += "planning:\n";
    std::stringstream planning(ConfigToYaml(file.planning));
    for (std::string line; std::getline(planning, line);) text += "  " + line + "\n";
  }
  return text;
}

}  // namespace grain
