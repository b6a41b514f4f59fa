# The plain state the kernels read and the engine owns: particles, contact lists,
# materials, walls, the periodic domain, Vec3, qs::Error. Depends on nothing of ours.
add_library(quicksand_state STATIC particles.cpp domain.cpp materials.cpp contacts.cpp)
target_include_directories(quicksand_state PUBLIC ${PROJECT_SOURCE_DIR})
