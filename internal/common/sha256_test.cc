#include "internal/common/sha256.h"

#include <gtest/gtest.h>

#include "internal/common/rng.h"

namespace vrc {
namespace {

TEST(Sha256Test, KnownVector) {
  Sha256 h;
  h.Update("abc");
  EXPECT_EQ(h.HexDigest(), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(Sha256Test, LengthPrefixSeparatesStrings) {
  Sha256 a, b;
  a.UpdateString("ab");
  a.UpdateString("c");
  b.UpdateString("a");
  b.UpdateString("bc");
  EXPECT_NE(a.HexDigest(), b.HexDigest());
}

TEST(Sha256Test, NegativeZeroIsZero) {
  Sha256 a, b;
  a.UpdateDouble(0.0);
  b.UpdateDouble(-0.0);
  EXPECT_EQ(a.HexDigest(), b.HexDigest());
}

TEST(RngTest, SameSeedSameSequenceAndRange) {
  Rng a(42), b(42), c(43);
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const double x = a.Uniform(-2.0, 3.0);
    EXPECT_EQ(x, b.Uniform(-2.0, 3.0));
    EXPECT_GE(x, -2.0);
    EXPECT_LT(x, 3.0);
    differs |= (x != c.Uniform(-2.0, 3.0));
    EXPECT_LT(a.UniformIndex(7), 7u);
    b.UniformIndex(7);
    c.UniformIndex(7);
  }
  EXPECT_TRUE(differs);
}

}  // namespace
}  // namespace vrc
