# grain_formats: readers and writers of grain's files.
add_library(grain_formats npy.cc)
target_link_libraries(grain_formats PUBLIC grain_common)
