# grain_runner: config binding and the commands; the `grain` executable.
add_library(grain_runner config.cc stage_table.cc baseline_stage.cc evaluation_json.cc metric_command.cc study_config.cc provenance.cc stages.cc executors/executor.cc executors/local.cc executors/batch.cc executors/scheduler.cc executors/slurm.cc executors/gridengine.cc sweep.cc
            model_stages.cc model_commands.cc plan_stages.cc render_stages.cc run_command.cc
            study_file.cc estimates.cc config_command.cc plan_command.cc render_command.cc report_commands.cc
            stage_graph.cc job_commands.cc)
target_link_libraries(grain_runner PUBLIC grain_metrics grain_formats grain_mpm grain_gns grain_planning grain_reports grain_scene yaml-cpp
                      PRIVATE nlohmann_json::nlohmann_json HDF5::HDF5 CLI11::CLI11)

add_executable(grain main.cc)
target_link_libraries(grain PRIVATE grain_runner grain_reports CLI11::CLI11 nlohmann_json::nlohmann_json)
