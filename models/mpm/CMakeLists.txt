# grain_mpm: the ground-truth MLS-MPM sand simulator.
add_library(grain_mpm material.cc simulator.cc)
target_link_libraries(grain_mpm PUBLIC grain_scene grain_common)
