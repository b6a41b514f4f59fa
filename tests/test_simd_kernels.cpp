#include <gtest/gtest.h>
TEST(SimdKernelPlaceholder, Builds) { SUCCEED(); }
