#pragma once
// The stages as one table (docs/architecture.md, "Data flow"): per stage, the stages whose
// outputs its jobs read, whether a study has it, how its jobs are built and how much memory
// one of them needs. The stage graph, `--force`, the dry run, the batch schedulers'
// dependencies and the record's stage order all come from it.
#include <string>
#include <vector>

#include "formats/store.h"
#include "runner/pipeline/stage.h"
#include "runner/pipeline/stages.h"
#include "runner/pipeline/study_file.h"

namespace grain {

// The jobs of the stages built so far, as a builder may read them: only its inputs (a
// read of another stage is a programming error, GRAIN_CHECK), and each read is noted, so
// that a test can hold every builder to the table.
class StageInputs {
 public:
  StageInputs(const std::vector<std::vector<StageJob>>* built, const std::vector<Stage>* allowed,
              std::vector<Stage>* read)
      : built_(built), allowed_(allowed), read_(read) {}
  const std::vector<StageJob>& operator()(Stage stage) const;

 private:
  const std::vector<std::vector<StageJob>>* built_;  // indexed by Stage
  const std::vector<Stage>* allowed_;
  std::vector<Stage>* read_;
};

// What a builder is given.
struct StageContext {
  const StudyFile& file;
  const Store& store;
  int log_every;  // train jobs' progress lines (--log-every)
  StageInputs inputs;
};

struct StageSpec {
  Stage stage;
  std::vector<Stage> inputs;                                    // the stages its jobs read
  bool (*present)(const StudyFile& file);                       // whether a study has it
  std::vector<StageJob> (*build)(const StageContext& context);  // its jobs (may be none)
  double (*memory_bytes)(const StudyConfig& study);             // one job's, for schedulers
};

// Every stage, in the order they run; an input always comes before the stages reading it.
const std::vector<StageSpec>& StageTable();
const StageSpec& SpecOf(Stage stage);

// The stages' names in order, comma-separated: "simulate, dataset, ..., render".
std::string StageList();

// One job's memory (bytes): what a batch scheduler is asked for.
double JobMemoryBytes(const StudyConfig& study, Stage stage);

}  // namespace grain
