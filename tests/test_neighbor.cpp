#include <gtest/gtest.h>
TEST(Placeholder_test_neighbor, Builds) { SUCCEED(); }
