#include <gtest/gtest.h>
TEST(EvalJob, Placeholder) {}
