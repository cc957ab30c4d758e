# grain_planning: the objective J, constraints and the planners (CMA-ES, NLopt, Ceres).
add_library(grain_planning cmaes.cc dynamics.cc problem.cc planner.cc)
find_package(Ceres REQUIRED)
find_package(NLopt REQUIRED)
target_link_libraries(grain_planning PUBLIC grain_common grain_metrics grain_scene grain_gns grain_mpm
                      PRIVATE Ceres::ceres NLopt::nlopt OpenMP::OpenMP_CXX)
