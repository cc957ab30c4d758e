# grain_formats: readers and writers of grain's files.
add_library(grain_formats atomic_file.cc npy.cc dataset.cc store.cc manifest.cc safetensors.cc records.cc summaries.cc
            benchmark_results.cc)
# records.h includes nlohmann/json_fwd.hpp: the JSON library is part of its interface.
# OpenSSL's libcrypto: SHA-256 for the store's manifests (formats/manifest.h).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
target_link_libraries(grain_formats PUBLIC grain_common nlohmann_json::nlohmann_json PRIVATE HDF5::HDF5
                                                                                            OpenSSL::Crypto)
