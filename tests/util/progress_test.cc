#include "core/util/progress.h"

#include <cstdio>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include "spdlog/sinks/ostream_sink.h"
#include "spdlog/spdlog.h"

namespace scape {
namespace {

// What a display wrote to a temporary stream.
std::string Contents(std::FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::string s;
  char buf[4096];
  for (size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) s.append(buf, n);
  return s;
}

ProgressDisplay::Options Forced(std::FILE* f) {
  ProgressDisplay::Options o;
  o.stream = f;
  o.force = true;
  o.redraw_s = 0;
  return o;
}

TEST(FormatProgress, CountsRateAndTimeLeft) {
  ProgressState s;
  s.label = "fit";
  s.unit = "frames";
  s.done = 2;
  s.total = 8;
  s.evaluations = 4000;
  s.elapsed_s = 10;
  // A quarter done in 10 s: 30 s left; 400 evaluations a second.
  EXPECT_EQ(FormatProgress(s, 8), "fit [##------] 2/8 frames  400 evaluations/s  0:30 left");
  s.done = 8;
  EXPECT_EQ(FormatProgress(s, 8), "fit [########] 8/8 frames  400 evaluations/s  0:10 in all");
  s.total = 0;  // unknown: no bar, no time left, the time taken
  s.evaluations = -1;
  EXPECT_EQ(FormatProgress(s, 8), "fit 8 frames  0:10");
  s.unit = "";
  s.elapsed_s = 75;
  EXPECT_EQ(FormatProgress(s, 8), "fit  1:15");
}

TEST(FormatProgress, FractionsAndLongTimes) {
  ProgressState s;
  s.label = "learn: pose deformations";
  s.fraction = 0.1;
  s.elapsed_s = 400;  // a tenth in 400 s: an hour left
  EXPECT_EQ(FormatProgress(s, 10), "learn: pose deformations [#---------]  10%  1:00:00 left");
  s.fraction = 0;  // nothing done yet: no estimate
  EXPECT_EQ(FormatProgress(s, 4), "learn: pose deformations [----]   0%");
}

TEST(ProgressDisplay, DrawsInPlaceOnATerminalAndClearsAtTheEnd) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ProgressDisplay p("fit", "frames", 4, Forced(f));
    EXPECT_TRUE(p.drawing());
    p.Update(1, 100);
    p.Line("frame 0: precision 0.97");
    p.Update(4, 400);
  }
  const std::string out = Contents(f);
  EXPECT_NE(out.find("\rfit ["), std::string::npos) << out;
  EXPECT_NE(out.find("1/4 frames"), std::string::npos) << out;
  EXPECT_NE(out.find("4/4 frames"), std::string::npos) << out;
  // The line went above the bar: the bar cleared, the line, the bar drawn again.
  EXPECT_NE(out.find("\r\033[Kframe 0: precision 0.97\n\rfit ["), std::string::npos) << out;
  // The display ends with its line cleared.
  EXPECT_EQ(out.substr(out.size() - 4), "\r\033[K");
  std::fclose(f);
}

TEST(ProgressDisplay, WritesNothingButLinesWhenNotATerminal) {
  std::FILE* f = std::tmpfile();  // a file is no terminal
  ASSERT_NE(f, nullptr);
  ProgressDisplay::Options o;
  o.stream = f;
  {
    ProgressDisplay p("fit", "frames", 4, o);
    EXPECT_FALSE(p.drawing());
    p.Update(1, 100);
    p.Line("frame 0");
    p.Update(4, 400);
  }
  EXPECT_EQ(Contents(f), "frame 0\n");
  std::fclose(f);
}

TEST(ProgressDisplay, AnInnerDisplayTakesTheTerminalUntilItEnds) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  {
    ProgressDisplay outer("bench", "fits", 2, Forced(f));
    outer.Update(0);
    {
      ProgressDisplay inner("fit", "frames", 3, Forced(f));
      inner.Update(1);
      outer.Update(1);  // shown only as the inner one's head
      inner.Update(2);
    }
    // The outer one draws again, with what it was told meanwhile.
  }
  const std::string out = Contents(f);
  EXPECT_NE(out.find("\rbench 0/2 > fit [########----------------] 1/3 frames"), std::string::npos)
      << out;
  EXPECT_NE(out.find("\rbench 1/2 > fit ["), std::string::npos) << out;
  const size_t inner_end = out.rfind("2/3 frames");
  EXPECT_NE(out.find("1/2 fits", inner_end), std::string::npos) << out;
  EXPECT_EQ(out.find("1/2 fits"), out.rfind("1/2 fits")) << "drawn once, after the inner: " << out;
  std::fclose(f);
}

TEST(ProgressDisplay, DrawsNothingWhenProgressIsTurnedOff) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  EnableProgress(false);  // a main's --no-progress
  {
    ProgressDisplay p("fit", "frames", 4, Forced(f));
    EXPECT_FALSE(p.drawing());
    p.Update(2);
  }
  EnableProgress(true);
  EXPECT_EQ(Contents(f), "");
  std::fclose(f);
}

TEST(ProgressAwareSink, ALogLineClearsTheBarAndRedrawsIt) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  std::ostringstream log;
  auto inner = std::make_shared<spdlog::sinks::ostream_sink_mt>(log);
  auto logger = std::make_shared<spdlog::logger>("progress_test", ProgressAwareSink(inner));
  logger->set_pattern("%v");
  {
    ProgressDisplay p("fit", "frames", 4, Forced(f));
    p.Update(1);
    const size_t before = Contents(f).size();
    logger->info("a log line");
    const std::string after = Contents(f).substr(before);
    // Cleared for the line, then drawn again.
    EXPECT_EQ(after.rfind("\r\033[K", 0), 0u) << after;
    EXPECT_NE(after.find("1/4 frames"), std::string::npos) << after;
  }
  EXPECT_EQ(log.str(), "a log line\n");
  std::fclose(f);
}

}  // namespace
}  // namespace scape
