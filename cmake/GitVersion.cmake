# Generates build_info.cc with the git commit at build time (not only at configure time),
# so `grain --version` and every summary name the commit that was built.
set(GRAIN_BUILD_INFO_CC "${CMAKE_BINARY_DIR}/generated/build_info.cc")
add_custom_target(grain_build_info_gen
  COMMAND ${CMAKE_COMMAND}
    -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
    -DOUTPUT=${GRAIN_BUILD_INFO_CC}
    -DVERSION=${PROJECT_VERSION}
    -DBUILD_TYPE=${CMAKE_BUILD_TYPE}
    -P ${CMAKE_SOURCE_DIR}/cmake/WriteBuildInfo.cmake
  BYPRODUCTS ${GRAIN_BUILD_INFO_CC}
  COMMENT "Recording git commit")
