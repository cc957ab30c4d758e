#pragma once
// Helpers of the tests that run whole studies (run_test.cc, slurm_test.cc).
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "formats/safetensors.h"

namespace grain::testing {

// The smoke study made smaller still: 5 + 10 frames, 20 optimiser steps per model.
inline constexpr const char* kTinySmoke =
    " --set simulator.settle_frames=5 --set simulator.frames=10 --set sweep.base.train.steps=20"
    " --set sweep.base.train.steps_per_epoch=10 --set planning.problem.horizon=6"
    " --set planning.planner.iterations=1 --set planning.planner.budget=9";

// The whole job.log of a running job of `stage` (in its temporary folder under
// `out`/store) once a line of it holds `text`, waiting up to `seconds`; "" when none did.
inline std::string WaitForRunningLog(const std::string& out, const std::string& stage, const std::string& text,
                                     double seconds = 120) {
  namespace fs = std::filesystem;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    std::error_code error;
    for (const auto& entry : fs::directory_iterator(fs::path(out) / "store" / stage, error)) {
      if (entry.path().filename().string().rfind(".tmp-", 0) != 0) continue;
      std::ifstream log(entry.path() / "job.log");
      const std::string whole((std::istreambuf_iterator<char>(log)), {});
      if (whole.find(text) != std::string::npos) return whole;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return "";
}

// Whether two train folders hold bit-identical models (every tensor of model.safetensors;
// its metadata holds provenance, which differs); the first difference in *why.
inline bool SameModel(const std::string& a_folder, const std::string& b_folder, std::string* why) {
  namespace fs = std::filesystem;
  const auto a = ReadSafetensors((fs::path(a_folder) / "model.safetensors").string()).tensors;
  const auto b = ReadSafetensors((fs::path(b_folder) / "model.safetensors").string()).tensors;
  if (a.size() != b.size()) {
    *why = "different tensor counts";
    return false;
  }
  for (const auto& [name, tensor] : a) {
    const auto other = b.find(name);
    if (other == b.end() || other->second.data.size() != tensor.data.size() ||
        std::memcmp(tensor.data.data(), other->second.data.data(), tensor.data.size() * sizeof(float)) != 0) {
      *why = "tensor " + name + " differs";
      return false;
    }
  }
  return true;
}

}  // namespace grain::testing
