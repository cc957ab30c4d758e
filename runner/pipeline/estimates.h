#pragma once
// The study's MPM scene, and the cost estimates of the stages' jobs (seconds of work on one
// core, what --dry-run adds up), from the rates bench/README.md measures, in one place.
#include <string>

#include "models/gns/model_config.h"
#include "models/mpm/simulator.h"
#include "runner/pipeline/study_config.h"

namespace grain {

// The scene a study's simulator runs: its container and cup (`cup_present` false for the
// training trajectory with no cup).
MpmScene StudyScene(const StudyConfig& study, bool cup_present = true);

// The size of one trajectory of a study.
struct StudySize {
  double sand = 0;                // sand particles the simulator samples
  double cup = 0;                 // cup particles of the GNS's graph
  double substeps_per_frame = 0;  // MPM substeps per recorded frame
  double particles() const { return sand + cup; }
};
// Requires CheckStudyFits(study) to have passed (it samples the sand and the cup).
StudySize SizeOf(const StudyConfig& study);

// Throws UserError naming `path`, the keys and the estimate when one simulate job (its grid,
// sand and recorded frames) or the training split (every trajectory's particles over every
// frame, which the dataset and train jobs hold) needs more memory than there is. Counts
// without sampling: a typo (dataset.per_family: 1e8, a cup particle_spacing of 1e-7) is an
// error at once, even under --dry-run.
void CheckStudyFits(const StudyConfig& study, const std::string& path);

// The memory one job holds at most, in bytes (for a cluster's --mem), plus the process
// itself: a simulate job its sand and recorded frames; a job of any other stage the
// dataset's splits, which it reads whole. Requires CheckStudyFits(study) to have passed.
// runner/stage_table.h's JobMemoryBytes picks one per stage.
double SimulateJobMemoryBytes(const StudyConfig& study);
double DatasetReaderMemoryBytes(const StudyConfig& study);

// Rates measured on this machine's cores (bench/README.md).
constexpr double kMpmParticleSubstepsPerSecond = 3e6;  // BM_MpmSubstep
constexpr double kGnsFlopsPerSecond = 7e10;            // a training step of small.yaml's base model
constexpr double kSinkhornSeconds1360 = 0.026;         // one S_eps at 1,360 points; grows as N^2

// `frames` MPM frames of `sand` particles at `substeps_per_frame` substeps.
double MpmSeconds(double sand, double substeps_per_frame, double frames);
// One S_eps between two clouds of `sand` points.
double SinkhornSeconds(double sand);
// One forward pass of `model` over `particles` (edges from the neighbour cap, else ~30 per
// particle, what R = 0.015 m gives at the smoke grid), graph and features included.
double ForwardSeconds(const ModelConfig& model, double particles);

}  // namespace grain
