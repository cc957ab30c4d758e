# grain_gns: the learned simulator (graph, features, network, training, rollout).
add_library(grain_gns graph.cc mlp.cc bf16.cc features.cc cup_frame.cc unroll.cc pose_adjoint.cc network.cc optimizer.cc sample.cc rollout.cc trainer.cc evaluate.cc
            checkpoint.cc train_state.cc baselines.cc)
target_link_libraries(grain_gns PUBLIC grain_common grain_formats grain_metrics grain_scene PRIVATE nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
# The GNS shares row tiles among threads itself (tiles.h); Eigen stays single-threaded.
target_compile_definitions(grain_gns PRIVATE EIGEN_DONT_PARALLELIZE)
