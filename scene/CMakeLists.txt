# grain_scene: the pouring world: container, cup, poses, trajectories.
add_library(grain_scene scene_config.cc cup.cc pchip.cc trajectory.cc)
target_link_libraries(grain_scene PUBLIC grain_common)
