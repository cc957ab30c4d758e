#pragma once
// `grain run STUDY.yaml`: the stage graph of a study, executed against the store.
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "runner/plan_stages.h"
#include "runner/study_config.h"
#include "runner/sweep.h"

namespace grain {

struct RunRequest {
  std::string study_path;            // the study YAML
  std::string out = "out";           // <out>/store and <out>/studies
  int jobs = 0;                      // jobs at once; 0 = the number of cores
  int threads = 1;                   // threads in all
  std::vector<std::string> sets;     // --set overrides
  bool dry_run = false;              // print the graph and estimates, do nothing
  std::vector<std::string> force;    // stages to redo, with the stages after them
  int log_every = 100;               // train jobs log their progress every this many steps
};

// A study file: the fixed sections, and the sweep (when the file has one) expanded.
struct StudyFile {
  StudyConfig study;
  bool has_sweep = false;
  YAML::Node sweep_node;  // as written (with --set overrides applied)
  Sweep sweep;
  bool has_planning = false;
  PlanningSection planning;
};
// Throws UserError for a bad file, key or value (runner/config.h).
StudyFile LoadStudy(const std::string& path, const std::vector<std::string>& sets);
// The study as YAML: the fixed sections, the sweep as written and a comment naming its
// points, the planning section (what study.yaml holds and `grain config study` prints).
std::string StudyFileYaml(const StudyFile& file);

// Returns the process exit code: 0 when every stage completed (numerical failures of
// single trajectories are recorded and reported, not fatal), 1 when a job could not be
// done or no usable dataset came out (every training trajectory failed).
// Throws UserError for a bad study before any work.
int RunStudy(const RunRequest& request);

}  // namespace grain
