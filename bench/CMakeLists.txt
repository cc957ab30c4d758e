# Google Benchmark microbenchmarks: BM_<What>/<size>. Run build/bench/grain_bench.
add_executable(grain_bench metrics_bench.cc mpm_bench.cc gns_bench.cc unroll_bench.cc pose_gradient_bench.cc planning_bench.cc render_bench.cc
                           peak_bench.cc bf16_bench.cc)
target_link_libraries(grain_bench PRIVATE grain_metrics grain_formats grain_mpm grain_gns grain_planning grain_runner grain_reports benchmark::benchmark)

find_package(OpenMP REQUIRED COMPONENTS CXX)
target_link_libraries(grain_bench PRIVATE OpenMP::OpenMP_CXX)
target_compile_definitions(grain_bench PRIVATE GRAIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# oneDNN, where installed (scripts/setup.sh --peers): BM_TileProduct's side-by-side kernel.
find_path(DNNL_INCLUDE_DIR dnnl.hpp)
find_library(DNNL_LIBRARY dnnl)
if(DNNL_INCLUDE_DIR AND DNNL_LIBRARY)
  target_compile_definitions(grain_bench PRIVATE GRAIN_HAS_DNNL)
  target_include_directories(grain_bench SYSTEM PRIVATE ${DNNL_INCLUDE_DIR})
  target_link_libraries(grain_bench PRIVATE ${DNNL_LIBRARY})
endif()
