#include "internal/common/quote.h"

#include <gtest/gtest.h>

#include <string>

namespace vrc {
namespace {

TEST(QuoteTest, ShortTextIsQuotedWhole) {
  EXPECT_EQ(QuoteClientText("abc"), "abc");
  EXPECT_EQ(QuoteClientText(std::string(64, 'e')), std::string(64, 'e'));
  EXPECT_EQ(QuoteClientText(""), "(empty)");
}

TEST(QuoteTest, LongTextIsCutAndItsLengthSaid) {
  EXPECT_EQ(QuoteClientText(std::string(5000, 'x')), std::string(80, 'x') + "... (5000 bytes)");
  EXPECT_EQ(BoundMessage("abcdef", 3), "abc... (6 bytes)");
  EXPECT_EQ(BoundMessage("abc", 3), "abc");
}

TEST(QuoteTest, NoUtf8CharacterIsCut) {
  // "aé" is 61 C3 A9: a cut after two bytes would leave half of the é.
  EXPECT_EQ(BoundMessage("a\xC3\xA9z", 2), "a... (4 bytes)");
  EXPECT_EQ(BoundMessage("a\xC3\xA9z", 3), "a\xC3\xA9... (4 bytes)");
}

}  // namespace
}  // namespace vrc
