add_subdirectory(mpm)
