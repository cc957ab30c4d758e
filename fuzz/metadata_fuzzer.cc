// libFuzzer target: a dataset's metadata.json (formats/dataset.h's ReadMetadata). Every
// input must be read or refused with a UserError.
#include "common/error.h"
#include "formats/dataset.h"
#include "fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = grain::fuzz::WriteInput(data, size, "metadata.json");
  try {
    grain::ReadMetadata(path);
  } catch (const grain::UserError&) {
  }
  return 0;
}
