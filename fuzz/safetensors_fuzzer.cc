// libFuzzer target: a safetensors checkpoint (formats/safetensors.h), then the model config
// its metadata carries, as `grain rollout` and `grain plan` load it (models/gns/checkpoint.h).
// Every input must be read or refused with a UserError.
#include "common/error.h"
#include "formats/safetensors.h"
#include "fuzz/fuzz_input.h"
#include "models/gns/checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = grain::fuzz::WriteInput(data, size, "model.safetensors");
  try {
    grain::ReadSafetensors(path);
    grain::LoadCheckpoint(path);
  } catch (const grain::UserError&) {
  }
  return 0;
}
