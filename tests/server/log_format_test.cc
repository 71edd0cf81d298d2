// The JSON log lines' fields: every key=value pair of a message becomes a JSON member of the
// right type, quoted values may hold spaces and quotes, and everything is escaped.

#include "server/log_format.h"

#include <gtest/gtest.h>

namespace scape::server {
namespace {

TEST(JsonLogFields, PairsBecomeTypedMembers) {
  EXPECT_EQ(JsonLogFields("rpc=StreamFit session=s-00ab frame=3 status=OK seconds=0.412 "
                          "tracked=true stopped=false"),
            "\"message\":\"rpc=StreamFit session=s-00ab frame=3 status=OK seconds=0.412 "
            "tracked=true stopped=false\",\"rpc\":\"StreamFit\",\"session\":\"s-00ab\","
            "\"frame\":3,\"status\":\"OK\",\"seconds\":0.412,\"tracked\":true,\"stopped\":false");
}

TEST(JsonLogFields, QuotedValuesHoldSpacesAndQuotes) {
  EXPECT_EQ(JsonLogFields(R"(rpc=Fit status=INVALID_ARGUMENT error="rig: camera "c1" is bad" x=1)"),
            R"("message":"rpc=Fit status=INVALID_ARGUMENT error=\"rig: camera \"c1\" is bad\" )"
            R"(x=1","rpc":"Fit","status":"INVALID_ARGUMENT","error":"rig: camera \"c1\" is bad",)"
            R"("x":1)");
  // Unterminated: the rest of the message.
  EXPECT_EQ(JsonLogFields(R"(error="open)"), R"("message":"error=\"open","error":"open")");
}

TEST(JsonLogFields, WordsReservedKeysAndOddNumbersStayInTheMessage) {
  EXPECT_EQ(JsonLogFields("scaped shutting down: 10.0 s"),
            "\"message\":\"scaped shutting down: 10.0 s\"");
  // Reserved names, upper-case keys and empty keys are not members; numbers JSON cannot hold are
  // strings.
  EXPECT_EQ(JsonLogFields("level=9 Key=1 =2 n=007 m=1. k=inf j=-0.5e3"),
            "\"message\":\"level=9 Key=1 =2 n=007 m=1. k=inf j=-0.5e3\",\"n\":\"007\","
            "\"m\":\"1.\",\"k\":\"inf\",\"j\":-0.5e3");
  EXPECT_EQ(JsonLogFields("x=1.e5 y=2.5e-3"),
            "\"message\":\"x=1.e5 y=2.5e-3\",\"x\":\"1.e5\",\"y\":2.5e-3");
  // Bytes that are not UTF-8 are escaped one by one; UTF-8 text stays as it is.
  EXPECT_EQ(JsonLogFields("p=\xff\xfe"),
            "\"message\":\"p=\\u00ff\\u00fe\",\"p\":\"\\u00ff\\u00fe\"");
  EXPECT_EQ(JsonLogFields("p=\xce\xb1"), "\"message\":\"p=\xce\xb1\",\"p\":\"\xce\xb1\"");
  EXPECT_EQ(JsonLogFields("a=\"tab\there\" b=\x01"),
            "\"message\":\"a=\\\"tab\\there\\\" b=\\u0001\",\"a\":\"tab\\there\","
            "\"b\":\"\\u0001\"");
}

}  // namespace
}  // namespace scape::server
