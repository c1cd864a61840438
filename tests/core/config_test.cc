#include <gtest/gtest.h>
#include "ethead/core/config.h"
TEST(Config, Smoke) { EXPECT_EQ(ethead::ParseJson("{}", "x").size(), 0u); }
