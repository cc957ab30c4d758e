// libFuzzer target: a study YAML, as `grain run STUDY --dry-run` reads it: bound strictly,
// the sweep expanded, sizes checked, the stage graph built with its estimates. Every input
// must be planned or refused with a UserError, within the fuzzer's time and memory limits.
#include <cstdio>

#include "common/error.h"
#include "fuzz/fuzz_input.h"
#include "runner/cli/run_command.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  grain::RunRequest request;
  request.study_path = grain::fuzz::WriteInput(data, size, "study.yaml");
  request.out = request.study_path + ".out";
  request.dry_run = true;
  request.jobs = 1;
  try {
    grain::RunStudy(request);
  } catch (const grain::UserError&) {
  }
  return 0;
}
