# The engine: System (integrator, walls, servo hooks), neighbour lists, guards.
# No files, no command line.
add_library(quicksand_engine STATIC neighbor.cpp system.cpp guards.cpp wall_program.cpp thread_governor.cpp)
target_link_libraries(quicksand_engine PUBLIC quicksand_kernels quicksand_state OpenMP::OpenMP_CXX PRIVATE fmt::fmt)
