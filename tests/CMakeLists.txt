include(GoogleTest)
set(GRAIN_TEST_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

function(grain_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main grain_runner grain_scene grain_mpm)
  target_compile_definitions(${name} PRIVATE
    GRAIN_TEST_DATA_DIR="${GRAIN_TEST_DATA_DIR}"
    GRAIN_EXECUTABLE="$<TARGET_FILE:grain>"
    GRAIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

grain_test(common_fields_test common/fields_test.cc)
grain_test(formats_npy_test formats/npy_test.cc)
grain_test(formats_dataset_test formats/dataset_test.cc)
grain_test(metrics_sinkhorn_test metrics/sinkhorn_test.cc)
grain_test(metrics_fast_exp_test metrics/fast_exp_test.cc)
grain_test(metrics_wasserstein_test metrics/wasserstein_test.cc)
grain_test(metrics_chamfer_test metrics/chamfer_test.cc)
grain_test(scene_pchip_test scene/pchip_test.cc)
grain_test(scene_cup_test scene/cup_test.cc)
grain_test(scene_trajectory_test scene/trajectory_test.cc)
grain_test(models_mpm_simulator_test models/mpm/simulator_test.cc)
grain_test(runner_config_test runner/config_test.cc)
grain_test(runner_cli_test runner/cli_test.cc)
grain_test(runner_run_test runner/run_test.cc)
add_dependencies(runner_cli_test grain)
add_dependencies(runner_run_test grain)
