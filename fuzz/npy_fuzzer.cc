// libFuzzer target: an .npy file as grain reads a point cloud or weights (formats/npy.h).
// Every input must be read or refused with a UserError; anything else (a crash, another
// exception, a sanitizer report, an allocation past the fuzzer's limit) is a bug.
#include "common/error.h"
#include "formats/npy.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = grain::fuzz::WriteInput(data, size, "input.npy");
  try {
    const grain::NpyArray array = grain::ReadNpy(path);
    if (array.shape.size() == 2 && array.shape[1] == 3) grain::ReadPositions(path);
  } catch (const grain::UserError&) {
  }
  return 0;
}
