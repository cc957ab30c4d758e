# grain_common: the few types every module shares (errors, positions, option fields,
# build provenance). Depends on nothing of grain.
add_library(grain_common ${GRAIN_BUILD_INFO_CC} error.cc fields.cc memory.cc parallel.cc timestamp.cc yaml_documents.cc)
add_dependencies(grain_common grain_build_info_gen)
target_include_directories(grain_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(grain_common PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX)
