# runner: three libraries, one per folder, each depending only on those before it, and the
# `grain` executable (build/runner/grain).
#   grain_pipeline   pipeline/: a study read whole (config binding, sweep, the executor
#                    section), the stage table and graph, the stages' jobs
#   grain_executors  executors/: how a graph's jobs run (local, batch schedulers)
#   grain_cli        cli/: the subcommands
# grain_runner is all three, for what links the whole runner (tests, benchmarks).
add_library(grain_pipeline
            pipeline/config.cc pipeline/study_config.cc pipeline/study_file.cc pipeline/sweep.cc
            pipeline/stage_table.cc pipeline/stage_graph.cc pipeline/stages.cc pipeline/baseline_stage.cc
            pipeline/model_stages.cc pipeline/plan_stages.cc pipeline/render_stages.cc pipeline/evaluation_records.cc
            pipeline/estimates.cc pipeline/provenance.cc)
target_link_libraries(grain_pipeline PUBLIC grain_metrics grain_formats grain_mpm grain_gns grain_planning grain_reports
                      grain_scene yaml-cpp nlohmann_json::nlohmann_json PRIVATE HDF5::HDF5)

add_library(grain_executors executors/executor.cc executors/local.cc executors/batch.cc executors/scheduler.cc
            executors/slurm.cc executors/gridengine.cc)
target_link_libraries(grain_executors PUBLIC grain_pipeline)

add_library(grain_cli cli/run_command.cc cli/model_commands.cc cli/plan_command.cc cli/render_command.cc
            cli/report_commands.cc cli/metric_command.cc cli/config_command.cc cli/job_commands.cc
            cli/prune_command.cc)
target_link_libraries(grain_cli PUBLIC grain_executors grain_pipeline PRIVATE CLI11::CLI11 HDF5::HDF5)

add_library(grain_runner INTERFACE)
target_link_libraries(grain_runner INTERFACE grain_cli grain_executors grain_pipeline)

add_executable(grain cli/main.cc)
target_link_libraries(grain PRIVATE grain_cli grain_reports CLI11::CLI11 nlohmann_json::nlohmann_json)
