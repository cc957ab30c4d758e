#pragma once
// Provenance of this binary, filled in at build time (cmake/WriteBuildInfo.cmake).

namespace grain {

const char* BuildVersion();  // e.g. "0.1.0"
const char* BuildCommit();   // short git commit, "-dirty" when built from changed files
const char* BuildType();     // CMAKE_BUILD_TYPE, e.g. "Release"

}  // namespace grain
