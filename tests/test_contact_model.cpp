#include <gtest/gtest.h>
TEST(Placeholder_test_contact_model, Builds) { SUCCEED(); }
