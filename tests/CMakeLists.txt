include(GoogleTest)
set(GRAIN_TEST_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

# grain_test(NAME SOURCE LIBRARY...): a test links the library it tests (and, through it,
# what that library depends on) and nothing else, so that a test which reaches past its
# library's layer fails to link.
function(grain_test name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE GTest::gtest_main ${ARGN})
  target_compile_definitions(${name} PRIVATE
    GRAIN_TEST_DATA_DIR="${GRAIN_TEST_DATA_DIR}"
    GRAIN_EXECUTABLE="$<TARGET_FILE:grain>"
    GRAIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()

grain_test(common_fields_test common/fields_test.cc grain_common)
grain_test(formats_npy_test formats/npy_test.cc grain_formats)
grain_test(formats_dataset_test formats/dataset_test.cc grain_formats HDF5::HDF5)  # H5Fget_obj_count: no file left open
grain_test(formats_safetensors_test formats/safetensors_test.cc grain_formats)
grain_test(formats_records_test formats/records_test.cc grain_formats)
grain_test(formats_summaries_test formats/summaries_test.cc grain_formats)
grain_test(formats_store_test formats/store_test.cc grain_formats)
# The metrics tests read their reference clouds (tests/data/ot/*.npy) with the formats library.
grain_test(metrics_sinkhorn_test metrics/sinkhorn_test.cc grain_metrics grain_formats)
grain_test(metrics_fast_exp_test metrics/fast_exp_test.cc grain_metrics)
grain_test(metrics_softmin_test metrics/softmin_test.cc grain_metrics)
grain_test(metrics_wasserstein_test metrics/wasserstein_test.cc grain_metrics grain_formats)
grain_test(metrics_chamfer_test metrics/chamfer_test.cc grain_metrics)
grain_test(scene_pchip_test scene/pchip_test.cc grain_scene)
grain_test(scene_cup_test scene/cup_test.cc grain_scene)
grain_test(scene_trajectory_test scene/trajectory_test.cc grain_scene)
grain_test(models_mpm_simulator_test models/mpm/simulator_test.cc grain_mpm)
grain_test(models_mpm_material_test models/mpm/material_test.cc grain_mpm)
grain_test(models_gns_graph_test models/gns/graph_test.cc grain_gns)
grain_test(models_gns_mlp_test models/gns/mlp_test.cc grain_gns)
grain_test(models_gns_bf16_test models/gns/bf16_test.cc grain_gns)
grain_test(models_gns_features_test models/gns/features_test.cc grain_gns)
grain_test(models_gns_cup_frame_test models/gns/cup_frame_test.cc grain_gns)
grain_test(models_gns_unroll_test models/gns/unroll_test.cc grain_gns)
grain_test(models_gns_pose_adjoint_test models/gns/pose_adjoint_test.cc grain_gns)
grain_test(models_gns_network_test models/gns/network_test.cc grain_gns)
grain_test(models_gns_optimizer_test models/gns/optimizer_test.cc grain_gns)
grain_test(models_gns_sample_test models/gns/sample_test.cc grain_gns)
grain_test(models_gns_rollout_test models/gns/rollout_test.cc grain_gns)
grain_test(models_gns_trainer_test models/gns/trainer_test.cc grain_gns)
grain_test(models_gns_checkpoint_test models/gns/checkpoint_test.cc grain_gns)
grain_test(models_gns_evaluate_test models/gns/evaluate_test.cc grain_gns)
grain_test(models_gns_baselines_test models/gns/baselines_test.cc grain_gns)
grain_test(runner_config_test runner/pipeline/config_test.cc grain_pipeline)
grain_test(runner_sweep_test runner/pipeline/sweep_test.cc grain_pipeline)
grain_test(runner_executor_test runner/executors/executor_test.cc grain_executors)
grain_test(runner_stage_table_test runner/pipeline/stage_table_test.cc grain_pipeline)
grain_test(runner_addresses_test runner/pipeline/addresses_test.cc grain_pipeline)
grain_test(runner_cli_test runner/cli/cli_test.cc grain_cli)
grain_test(runner_run_test runner/cli/run_test.cc grain_cli)
add_dependencies(runner_cli_test grain)
add_dependencies(runner_run_test grain)

# The batch executor against a real single-node scheduler, one executable per scheduler
# from tests/runner/executors/batch_test.cc: Slurm (the slurm_up fixture starts one with
# scripts/slurm-up.sh) and Grid Engine (gridengine_up, scripts/sge-up.sh); where one cannot
# start, its script says why and its tests skip with that reason; the down fixtures stop
# what was started. One cluster test at a time: they share the 2-core machine.
set(GRAIN_SLURM_DIR "${CMAKE_BINARY_DIR}/slurm")
set(GRAIN_SGE_DIR "${CMAKE_BINARY_DIR}/sge")
add_test(NAME slurm_up COMMAND bash -c "GRAIN_SLURM_DIR='${GRAIN_SLURM_DIR}' '${PROJECT_SOURCE_DIR}/scripts/slurm-up.sh'; rc=$?; [ $rc -eq 0 ] || [ $rc -eq 3 ]")
add_test(NAME slurm_down COMMAND bash -c "GRAIN_SLURM_DIR='${GRAIN_SLURM_DIR}' '${PROJECT_SOURCE_DIR}/scripts/slurm-down.sh'")
set_tests_properties(slurm_up PROPERTIES FIXTURES_SETUP slurm LABELS slurm)
set_tests_properties(slurm_down PROPERTIES FIXTURES_CLEANUP slurm LABELS slurm)
add_test(NAME gridengine_up COMMAND bash -c "GRAIN_SGE_DIR='${GRAIN_SGE_DIR}' '${PROJECT_SOURCE_DIR}/scripts/sge-up.sh'; rc=$?; [ $rc -eq 0 ] || [ $rc -eq 3 ]")
add_test(NAME gridengine_down COMMAND bash -c "GRAIN_SGE_DIR='${GRAIN_SGE_DIR}' '${PROJECT_SOURCE_DIR}/scripts/sge-down.sh'")
set_tests_properties(gridengine_up PROPERTIES FIXTURES_SETUP gridengine LABELS gridengine RESOURCE_LOCK cluster)
set_tests_properties(gridengine_down PROPERTIES FIXTURES_CLEANUP gridengine LABELS gridengine RESOURCE_LOCK cluster)
function(grain_batch_test name scheduler class label environment)
  add_executable(${name} runner/executors/batch_test.cc)
  target_link_libraries(${name} PRIVATE GTest::gtest_main grain_runner)
  target_compile_definitions(${name} PRIVATE GRAIN_TEST_DATA_DIR="${GRAIN_TEST_DATA_DIR}"
                             GRAIN_EXECUTABLE="$<TARGET_FILE:grain>" GRAIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             GRAIN_SCHEDULER="${scheduler}" GRAIN_TEST_CLASS=${class} ${ARGN})
  add_dependencies(${name} grain)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES
                       LABELS ${label} FIXTURES_REQUIRED ${label} RESOURCE_LOCK cluster TIMEOUT 900
                       ENVIRONMENT "${environment}")
endfunction()
grain_batch_test(runner_slurm_test slurm SlurmTest slurm "SLURM_CONF=${GRAIN_SLURM_DIR}/slurm.conf"
                 GRAIN_WITH_CLI_TESTS GRAIN_WITH_REQUEUE_TEST)
grain_batch_test(runner_gridengine_test gridengine GridEngineTest gridengine
                 "SGE_ROOT=${GRAIN_SGE_DIR}/root;SGE_CELL=default;SGE_QMASTER_PORT=6444;SGE_EXECD_PORT=6445"
                 GRAIN_WITH_REQUEUE_TEST)

# The PyTorch oracle of the GNS: grain writes a case, Debian's python3 + torch checks it.
add_executable(write_gns_case oracle/write_gns_case.cc)
target_link_libraries(write_gns_case PRIVATE grain_gns grain_formats)
add_test(NAME GnsTorchOracle.AccelerationsAndLossGradientsMatchPyTorch
         COMMAND sh -c "d=$(mktemp -d) && $<TARGET_FILE:write_gns_case> $d && /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/oracle/gns_torch_oracle.py $d; r=$?; rm -rf $d; exit $r")

# The hostile-input battery (scripts/hostile_inputs.py, docs/robustness.md) on a tiny smoke
# study: every input a named error (exit 2, naming the fault) or the right result; it fails
# on any internal error (exit 3), signal, silent acceptance, unclear message or run past 60 s.
add_test(NAME HostileInputs.EveryInputIsANamedErrorOrTheRightResultAndNoneAnInternalErrorCrashOrHang
         COMMAND sh -c "d=$(mktemp -d) && $<TARGET_FILE:grain> --threads 1 run ${PROJECT_SOURCE_DIR}/configs/smoke.yaml --out $d/out --set simulator.settle_frames=5 --set simulator.frames=10 --set sweep.base.train.steps=20 --set sweep.base.train.steps_per_epoch=10 --set planning.problem.horizon=6 --set planning.planner.iterations=1 --set planning.planner.budget=9 >/dev/null 2>&1 && /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/hostile_inputs.py --grain $<TARGET_FILE:grain> --study $d/out/studies/smoke; r=$?; rm -rf $d; exit $r")
set_tests_properties(HostileInputs.EveryInputIsANamedErrorOrTheRightResultAndNoneAnInternalErrorCrashOrHang
                     PROPERTIES TIMEOUT 900)

grain_test(planning_cmaes_test planning/cmaes_test.cc grain_planning)
grain_test(planning_planner_test planning/planner_test.cc grain_planning)
grain_test(planning_problem_test planning/problem_test.cc grain_planning)
grain_test(planning_gradient_test planning/gradient_test.cc grain_planning)
grain_test(planning_mpm_planning_test planning/mpm_planning_test.cc grain_planning)
grain_test(reports_render_test reports/render_test.cc grain_reports)
grain_test(reports_report_files_test reports/report_files_test.cc grain_reports)
grain_test(reports_compare_test reports/compare_test.cc grain_reports)
grain_test(reports_statistics_test reports/statistics_test.cc grain_reports)
