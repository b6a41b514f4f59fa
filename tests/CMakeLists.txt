find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(qs_tests
  test_contact_model.cpp
  test_neighbor.cpp
  test_invariants.cpp
  test_scene.cpp
  test_simd_kernels.cpp
  test_checkpoint.cpp
  test_from_checkpoint.cpp
  test_wall_program.cpp
)
target_link_libraries(qs_tests PRIVATE quicksand_app GTest::gtest GTest::gtest_main ${HDF5_LIBRARIES})
target_include_directories(qs_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})  # the checkpoint tests forge files
gtest_discover_tests(qs_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "unit")

# The study's protocols on small samples (about a minute in all).
add_executable(qs_protocols test_protocols.cpp)
target_link_libraries(qs_protocols PRIVATE quicksand_app GTest::gtest GTest::gtest_main)
gtest_discover_tests(qs_protocols DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "protocols" TIMEOUT 900)

add_test(NAME protocol_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/protocol_cli_test.sh $<TARGET_FILE:quicksand>)
set_tests_properties(protocol_cli PROPERTIES LABELS "protocols" TIMEOUT 900)

# Mutation fuzzing of every input (tests/fuzz/fuzz.py): each mutant must end as a
# clear refusal or a valid run, never a signal, a sanitizer report or a hang. A bounded
# number here (under the sanitizer build too, scripts/test.sh); scripts/fuzz.sh for hours.
find_program(QS_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(QS_PYTHON3)
  add_test(NAME fuzz_inputs COMMAND ${QS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/fuzz.py $<TARGET_FILE:quicksand>
           --cases 210 --seed 1 --timeout 120)
  set_tests_properties(fuzz_inputs PROPERTIES LABELS "fuzz" TIMEOUT 900)
endif()

# Output ownership: refused folders, --overwrite, locks (test names say "overwrite").
add_test(NAME output_overwrite COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_overwrite.sh $<TARGET_FILE:quicksand>)
set_tests_properties(output_overwrite PROPERTIES LABELS "protocols" TIMEOUT 900)
add_test(NAME live_log COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_live_log.sh $<TARGET_FILE:quicksand>
  ${PROJECT_SOURCE_DIR})
set_tests_properties(live_log PROPERTIES LABELS "protocols" TIMEOUT 900)
# Runs from a checkpoint: the same settings continue bitwise, changes listed, resume, import.
add_test(NAME from_checkpoint COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_from_checkpoint.sh $<TARGET_FILE:quicksand>
  ${PROJECT_SOURCE_DIR})
set_tests_properties(from_checkpoint PROPERTIES LABELS "protocols" TIMEOUT 600)
# Wall motion programs: positions, set-up at rest, resume, from a checkpoint, refusals.
add_test(NAME wall_program COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_wall_program.sh $<TARGET_FILE:quicksand>
  ${PROJECT_SOURCE_DIR})
set_tests_properties(wall_program PROPERTIES LABELS "protocols" TIMEOUT 600)

# Bitwise determinism across thread counts and kernel flavours.
add_executable(qs_determinism test_determinism.cpp)
target_link_libraries(qs_determinism PRIVATE quicksand_app GTest::gtest GTest::gtest_main)
gtest_discover_tests(qs_determinism DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "determinism" TIMEOUT 900)

# Parity with LIGGGHTS 3.8.0 (runs the Debian liggghts binary; skipped without it).
add_executable(qs_parity test_liggghts_parity.cpp)
target_link_libraries(qs_parity PRIVATE quicksand_app GTest::gtest GTest::gtest_main)
gtest_discover_tests(qs_parity DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "parity" TIMEOUT 900)

add_test(NAME cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:quicksand> ${CMAKE_SOURCE_DIR})
set_tests_properties(cli PROPERTIES LABELS "unit" TIMEOUT 300)

# Analysis measures, series files, fits and the figure script.
add_executable(qs_analysis_tests test_analysis.cpp)
target_link_libraries(qs_analysis_tests PRIVATE quicksand_analysis quicksand_checkpoint GTest::gtest GTest::gtest_main)
gtest_discover_tests(qs_analysis_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "unit" TIMEOUT 300)

# The analyze/figures commands through the quicksand binary.
add_executable(make_analysis_fixtures make_analysis_fixtures.cpp)
target_link_libraries(make_analysis_fixtures PRIVATE quicksand_analysis quicksand_checkpoint)
add_test(NAME analysis_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_analysis_cli.sh $<TARGET_FILE:quicksand>
         $<TARGET_FILE:make_analysis_fixtures>)
set_tests_properties(analysis_cli PROPERTIES LABELS "unit" TIMEOUT 300 SKIP_RETURN_CODE 77)

# Stability guards, stress tests and the integrator's convergence order.
add_executable(qs_stability test_stability.cpp)
target_link_libraries(qs_stability PRIVATE quicksand_engine GTest::gtest GTest::gtest_main)
if(QS_SANITIZE)
  target_compile_definitions(qs_stability PRIVATE QS_QUIET_STEPS=20000)  # 1e6 in other builds
endif()
gtest_discover_tests(qs_stability DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "unit" TIMEOUT 300)
# A guard trip through the CLI: non-zero exit, the message, the last checkpoint intact.
add_test(NAME guard_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_guard_cli.sh $<TARGET_FILE:quicksand>)
set_tests_properties(guard_cli PROPERTIES LABELS "unit" TIMEOUT 120)

# Checkpoints end to end: kill -9 and resume bitwise, info/import/resume refusals.
# (A sanitizer build runs ~40x slower: a shorter run there.)
if(QS_SANITIZE)
  set(QS_RESUME_STEPS 3000)
else()
  set(QS_RESUME_STEPS 40000)
endif()
add_test(NAME resume_kill9 COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_resume.sh $<TARGET_FILE:quicksand> ${CMAKE_SOURCE_DIR} ${QS_RESUME_STEPS})
set_tests_properties(resume_kill9 PROPERTIES LABELS "unit" TIMEOUT 180 SKIP_RETURN_CODE 77)
# The XDMF beside a checkpoint: datasets and shapes (h5dump), and ParaView's pvpython reads it (skipped without it).
add_test(NAME xdmf_paraview COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_xdmf.sh $<TARGET_FILE:quicksand> ${CMAKE_SOURCE_DIR})
set_tests_properties(xdmf_paraview PROPERTIES LABELS "unit" TIMEOUT 180 SKIP_RETURN_CODE 77)
# Trajectory dumps: frames = the engine's state bitwise, contacts, resume, ParaView's read.
add_test(NAME dump_paraview COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_dump.sh $<TARGET_FILE:quicksand> ${CMAKE_SOURCE_DIR})
set_tests_properties(dump_paraview PROPERTIES LABELS "protocols" TIMEOUT 600)

# Campaigns: serial vs `mpirun -n 3` bitwise, kill the process group and
# continue, refusals. Not under the sanitizers (OpenMPI's own allocations).
if(QS_MPI AND MPI_CXX_FOUND)
  set(QS_TEST_MPI ON)
else()
  set(QS_TEST_MPI OFF)
endif()
add_test(NAME campaign COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_campaign.sh $<TARGET_FILE:quicksand> ${QS_TEST_MPI})
set_tests_properties(campaign PROPERTIES LABELS "campaign" TIMEOUT 900)

# A campaign under a real (one-node, local) Slurm: stopped by a 1-minute time limit
# (SIGTERM: checkpoints, `interrupted` in the manifest), resubmitted to the end, bitwise
# equal to the uninterrupted campaign. It starts scripts/slurm-local.sh (which installs
# slurm-wlm and munge when missing; skipped when it cannot) and takes minutes, so only
# an explicit `ctest -C slurm -L slurm` runs it: a plain `ctest` (scripts/test.sh) does not.
add_test(NAME slurm_campaign CONFIGURATIONS slurm
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_slurm.sh $<TARGET_FILE:quicksand> ${CMAKE_SOURCE_DIR})
set_tests_properties(slurm_campaign PROPERTIES LABELS "slurm" TIMEOUT 3600 SKIP_RETURN_CODE 77 RUN_SERIAL ON)

# The layers: includes go only downwards (state <- kernels <- engine <- ...).
# The Python module: pytest (tests/python) and the examples of docs/python.md.
if(QS_PYTHON)
  add_test(NAME python COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_python.sh $<TARGET_FILE:quicksand>
           ${PROJECT_BINARY_DIR}/python ${CMAKE_SOURCE_DIR})
  set_tests_properties(python PROPERTIES LABELS "python" TIMEOUT 900 SKIP_RETURN_CODE 77)
endif()

add_test(NAME layers COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_layers.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(layers PROPERTIES LABELS "unit" TIMEOUT 60)

# One portable binary: no instruction beyond SSE2 outside the SIMD levels, and every
# level this CPU runs gives the scalar reference's bits.
add_test(NAME portable COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_portable.sh $<TARGET_FILE:quicksand>
         $<TARGET_FILE:qs_tests>)
set_tests_properties(portable PROPERTIES LABELS "unit" TIMEOUT 600)

# clang-tidy's bug-class checks (.clang-tidy) over the layers and the front end.
add_test(NAME tidy COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/tidy.sh ${CMAKE_BINARY_DIR})
set_tests_properties(tidy PROPERTIES LABELS "lint" TIMEOUT 900 SKIP_RETURN_CODE 77)
