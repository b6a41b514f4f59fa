find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(qs_tests
  test_contact_model.cpp
  test_neighbor.cpp
  test_invariants.cpp
  test_scene.cpp
)
target_link_libraries(qs_tests PRIVATE quicksand_app GTest::gtest GTest::gtest_main)
gtest_discover_tests(qs_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "unit")
