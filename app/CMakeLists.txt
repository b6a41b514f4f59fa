# The command-line front end: scene and case files, the LIGGGHTS bridge, the commands,
# campaigns. Its library is used by the tests and benchmarks too.
add_library(quicksand_app STATIC scene.cpp from_checkpoint.cpp liggghts_bridge.cpp run.cpp case.cpp protocol_cmd.cpp
  analysis_cmd.cpp checkpoint_cmd.cpp spawn.cpp campaign.cpp campaign_file.cpp campaign_manifest.cpp campaign_mpi.cpp
  output_folder.cpp console.cpp)
target_include_directories(quicksand_app PUBLIC ${TOML11_INCLUDE} ${CLI11_INCLUDE} ${PROJECT_BINARY_DIR}/generated)
target_compile_definitions(quicksand_app PUBLIC QS_VERSION="${PROJECT_VERSION}")
add_dependencies(quicksand_app qs_revision)
target_link_libraries(quicksand_app PUBLIC quicksand_protocols quicksand_analysis quicksand_checkpoint fmt::fmt)

# Campaigns across machines (`mpirun -n K quicksand campaign`): OpenMPI is optional;
# without it everything else builds and campaigns run on one machine.
option(QS_MPI "Use MPI for campaigns across machines when it is found" ON)
if(QS_MPI)
  find_package(MPI COMPONENTS CXX)
endif()
if(QS_MPI AND MPI_CXX_FOUND)
  target_compile_definitions(quicksand_app PRIVATE QS_HAVE_MPI)
  target_link_libraries(quicksand_app PRIVATE MPI::MPI_CXX)
  message(STATUS "quicksand: campaigns with MPI (${MPI_CXX_LIBRARY_VERSION_STRING})")
else()
  message(STATUS "quicksand: campaigns without MPI (install libopenmpi-dev for mpirun campaigns)")
endif()

add_executable(quicksand main.cpp)
set_target_properties(quicksand PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})  # build/quicksand
target_link_libraries(quicksand PRIVATE quicksand_app)
add_dependencies(quicksand qs_revision)
# cmake --install build --prefix PREFIX: PREFIX/bin/quicksand finds
# PREFIX/share/quicksand/figures.py (analysis::default_figures_script).
install(TARGETS quicksand RUNTIME DESTINATION bin)
