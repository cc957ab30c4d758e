// libFuzzer target: an HDF5 dataset split (formats/dataset.h's ReadSplit). Every input must
// be read or refused with a UserError.
#include "common/error.h"
#include "formats/dataset.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = grain::fuzz::WriteInput(data, size, "split.h5");
  try {
    const std::vector<grain::Trajectory> split = grain::ReadSplit(path);
    if (!split.empty()) grain::ComputeMotionStatistics(split);
  } catch (const grain::UserError&) {
  }
  return 0;
}
