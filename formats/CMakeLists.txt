# grain_formats: readers and writers of grain's files.
add_library(grain_formats atomic_file.cc npy.cc dataset.cc store.cc safetensors.cc records.cc)
target_link_libraries(grain_formats PUBLIC grain_common PRIVATE HDF5::HDF5 nlohmann_json::nlohmann_json)
