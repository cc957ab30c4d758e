# grain_metrics: distances between particle distributions.
add_library(grain_metrics softmin.cc sinkhorn.cc assignment.cc transport.cc wasserstein.cc chamfer.cc
            validation.cc)
target_link_libraries(grain_metrics PUBLIC grain_common)
