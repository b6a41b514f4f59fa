# The study's measures of a state and of a shear series (stress, e, D_r, z_m, fabric,
# cycles, initial liquefaction, instability): pure functions, no files.
add_library(quicksand_measures STATIC measures.cpp cycles.cpp series.cpp)
target_link_libraries(quicksand_measures PUBLIC quicksand_engine PRIVATE Eigen3::Eigen)  # fabric eigenvalues
