add_subdirectory(mpm)
add_subdirectory(gns)
