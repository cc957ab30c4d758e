# grain_reports: off-screen rendering (OSMesa), and later the HTML report and comparison.
# Debian's split OpenCV packages (libopencv-core-dev, ...) ship no CMake config or .pc file
# (the libopencv-dev metapackage would pull all of OpenCV): find the libraries directly.
find_path(OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
foreach(module core imgproc imgcodecs videoio)
  find_library(OPENCV_${module}_LIBRARY opencv_${module} REQUIRED)
  list(APPEND OPENCV_LIBRARIES ${OPENCV_${module}_LIBRARY})
endforeach()
find_library(OSMESA_LIBRARY OSMesa REQUIRED)
# The renderer is a module loaded on the first picture (render_plugin.h): OSMesa and OpenCV's
# video stack are 200-odd shared libraries that a command drawing nothing should not load.
# It uses grain's headers only (no grain library: they are not position-independent).
add_library(grain_render MODULE render_gl.cc)
target_include_directories(grain_render PRIVATE ${PROJECT_SOURCE_DIR} ${OPENCV_INCLUDE_DIR})
target_link_libraries(grain_render PRIVATE Eigen3::Eigen ${OSMESA_LIBRARY} ${OPENCV_LIBRARIES})
add_library(grain_reports render.cc report.cc compare.cc report_files.cc statistics.cc perf_compare.cc)
add_dependencies(grain_reports grain_render)
target_link_libraries(grain_reports PUBLIC grain_common grain_formats nlohmann_json::nlohmann_json
                      PRIVATE ${CMAKE_DL_LIBS} yaml-cpp)
target_compile_definitions(grain_reports PRIVATE
  GRAIN_DEFAULT_WEB_ASSETS="${PROJECT_SOURCE_DIR}/third_party/web/node_modules"
  GRAIN_RENDER_PLUGIN_PATH="$<TARGET_FILE:grain_render>")
