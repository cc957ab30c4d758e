# grain_formats: readers and writers of grain's files.
add_library(grain_formats atomic_file.cc npy.cc dataset.cc store.cc safetensors.cc records.cc summaries.cc
            benchmark_results.cc)
# records.h includes nlohmann/json_fwd.hpp: the JSON library is part of its interface.
target_link_libraries(grain_formats PUBLIC grain_common nlohmann_json::nlohmann_json PRIVATE HDF5::HDF5)
