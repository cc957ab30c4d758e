# libFuzzer targets, one per reader of files that other tools and people write. Built only
# with -DGRAIN_FUZZ=ON and clang (scripts/fuzz.sh does both); every library is compiled with
# -fsanitize=fuzzer-no-link,address,undefined, the targets link -fsanitize=fuzzer.
foreach(target npy split metadata safetensors study)
  add_executable(${target}_fuzzer ${target}_fuzzer.cc)
  target_include_directories(${target}_fuzzer PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_options(${target}_fuzzer PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(npy_fuzzer PRIVATE grain_formats)
target_link_libraries(split_fuzzer PRIVATE grain_formats)
target_link_libraries(metadata_fuzzer PRIVATE grain_formats)
target_link_libraries(safetensors_fuzzer PRIVATE grain_formats grain_gns)
target_link_libraries(study_fuzzer PRIVATE grain_runner)
