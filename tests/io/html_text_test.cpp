// The escaping every page of hullform shares (core/html.hpp).
#include <gtest/gtest.h>

#include <string>

#include "hullform/core/html.hpp"

namespace {

TEST(HtmlText, EachMarkupCharacterBecomesItsEntity) {
  EXPECT_EQ(hullform::html_escaped(R"(<a href="x">Tom's & Jerry's</a>)"),
            "&lt;a href=&quot;x&quot;&gt;Tom&#39;s &amp; Jerry&#39;s&lt;/a&gt;");
}

TEST(HtmlText, PlainTextAndUtf8PassUnchanged) {
  EXPECT_EQ(hullform::html_escaped("P-1042 stbd bow, 25 mm, \xc2\xb1"
                                   "10 mm"),
            "P-1042 stbd bow, 25 mm, \xc2\xb1"
            "10 mm");
  EXPECT_EQ(hullform::html_escaped(""), "");
}

TEST(HtmlText, ControlCharactersXmlForbidsBecomeQuestionMarks) {
  EXPECT_EQ(hullform::html_escaped(std::string("a\x01"
                                               "b\tc\nd\x1f",
                                               8)),
            "a?b\tc\nd?");
}

TEST(HtmlText, AnEntityInTheTextIsEscapedAgainNotTrusted) {
  EXPECT_EQ(hullform::html_escaped("&lt;"), "&amp;lt;");
}

}  // namespace
