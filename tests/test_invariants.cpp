#include <gtest/gtest.h>
TEST(Placeholder_test_invariants, Builds) { SUCCEED(); }
