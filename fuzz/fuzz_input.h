#pragma once
// The fuzz targets' one helper: grain's readers take paths, so each input is written to a
// file of this process's own (in /dev/shm when there is one: no disk traffic per input).
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include <sys/stat.h>

namespace grain::fuzz {

// Writes `data` to a file named `name` in this process's scratch folder; returns its path.
inline std::string WriteInput(const uint8_t* data, size_t size, const std::string& name) {
  static const std::string folder = [] {
    const std::string base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
    const std::string path = base + "/grain-fuzz-" + std::to_string(getpid());
    mkdir(path.c_str(), 0700);
    return path;
  }();
  const std::string path = folder + "/" + name;
  std::ofstream(path, std::ios::binary | std::ios::trunc)
      .write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

}  // namespace grain::fuzz
