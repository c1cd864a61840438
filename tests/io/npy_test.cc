#include <gtest/gtest.h>
#include "ethead/io/npy.h"
TEST(Npy, Smoke) { SUCCEED(); }
