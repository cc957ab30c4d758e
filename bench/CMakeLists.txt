# Google Benchmark microbenchmarks: BM_<What>/<size>. Run build/bench/grain_bench.
add_executable(grain_bench metrics_bench.cc mpm_bench.cc gns_bench.cc)
target_link_libraries(grain_bench PRIVATE grain_metrics grain_formats grain_mpm grain_gns benchmark::benchmark)
