#pragma once
// A study file read whole: the fixed sections (runner/study_config.h), the sweep expanded
// (runner/sweep.h) and the planning section (runner/plan_stages.h), and its YAML.
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "runner/pipeline/executor_config.h"
#include "runner/pipeline/plan_stages.h"
#include "runner/pipeline/study_config.h"
#include "runner/pipeline/sweep.h"

namespace grain {

// A study file: the fixed sections, and the sweep (when the file has one) expanded.
struct StudyFile {
  StudyConfig study;
  bool has_sweep = false;
  YAML::Node sweep_node;  // as written (with --set overrides applied)
  Sweep sweep;
  bool has_planning = false;
  PlanningSection planning;
  ExecutorConfig executor;  // the executor: section (defaults when the file has none)
};
// Throws UserError for a bad file, key or value (runner/config.h).
StudyFile LoadStudy(const std::string& path, const std::vector<std::string>& sets);
// The study as YAML: the fixed sections, the sweep as written and a comment naming its
// points, the planning section (what study.yaml holds and `grain config study` prints).
// The executor section is not part of it: how jobs are run changes no result.
std::string StudyFileYaml(const StudyFile& file);

}  // namespace grain
