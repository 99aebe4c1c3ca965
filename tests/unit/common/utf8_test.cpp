// UTF-8 checks (common/utf8.hpp): what is valid, and how the rest is kept.
#include "common/utf8.hpp"

#include <gtest/gtest.h>

namespace qcar {
namespace {

TEST(Utf8, ValidTextPassesAndTheFirstBadByteIsNamed) {
  EXPECT_FALSE(first_invalid_utf8("été, 25 µs, 🚗"));
  EXPECT_EQ(first_invalid_utf8("ab\xe9t\xe9"), 2u);       // Latin-1
  EXPECT_EQ(first_invalid_utf8("\xc0\xaf"), 0u);          // an overlong '/'
  EXPECT_EQ(first_invalid_utf8("x\xed\xa0\x80"), 1u);     // a UTF-16 surrogate
  EXPECT_EQ(first_invalid_utf8("\xf4\x90\x80\x80"), 0u);  // above U+10FFFF
  EXPECT_EQ(first_invalid_utf8("ok\xe2\x82"), 2u);        // cut short
}

TEST(Utf8, EachInvalidByteIsWrittenAsItsHexAndValidTextIsKept) {
  EXPECT_EQ(escape_invalid_utf8("\xe9" "chec \xc3\xa9t\xc3\xa9"), "\\xe9chec été");
  EXPECT_EQ(escape_invalid_utf8("plain"), "plain");
}

TEST(Utf8, PrintableTextHasNoTerminalControls) {
  EXPECT_EQ(printable_text("\x1b[2Jgone\a\ttab"), "\\x1b[2Jgone\\x07\ttab");
  EXPECT_EQ(printable_text("csi \xc2\x9b" "31m"), "csi \\u009b31m");
  EXPECT_EQ(printable_text("\xff" "é"), "\\xffé");
}

}  // namespace
}  // namespace qcar
