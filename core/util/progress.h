#pragma once

// A one-line progress display for long work on a terminal: a label, a bar, what is done of the
// whole, the evaluations per second and the time left, redrawn in place (at most every
// `redraw_s`) on a stream that is a terminal, and nothing at all on one that is not (a pipe, a
// file, CI), so logs and captured output stay clean.
//
//   fit [#########---------------] 3/8 frames  4,210 evaluations/s  0:21 left
//
// The lines the program prints meanwhile go above the bar: through Line(), or through the spdlog
// sink ProgressAwareSink, which clears the bar before a log line and redraws it after. One
// display is active at a time; a display made while another is active takes its place on the
// terminal until it ends, its line headed by the other's label and count (a benchmark's fits
// within the benchmark: "bench fit 2/6 > fit [###---] 1/4 frames ..."), then the other draws
// again.
// Thread-safe: workers may report from any thread.

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>

#include "spdlog/sinks/sink.h"

namespace scape {

// Whether `stream` is a terminal (isatty on its descriptor).
bool IsTerminal(std::FILE* stream);

// Turns every display made from now on off (false) or on (true, the start): the mains'
// --no-progress.
void EnableProgress(bool on);
bool ProgressEnabled();

// What the display shows at one moment; FormatProgress turns it into the line.
struct ProgressState {
  std::string label;         // what is running, e.g. "fit", "learn: pose deformations"
  std::string unit;          // what is counted, plural, e.g. "frames" ("" with fractions only)
  int64_t done = 0;          // of total
  int64_t total = 0;         // ≤ 0: unknown (no bar, no time left)
  double fraction = -1;      // in [0, 1] when the work reports a fraction instead of counts
  int64_t evaluations = -1;  // so far (< 0: not shown)
  double elapsed_s = 0;      // since the display began
};

// The line for `state`, `width` columns of bar: the time left is elapsed · (1 − f) / f for the
// fraction f done (shown once f > 0), the rate evaluations / elapsed; work of unknown size shows
// its count (when it has a unit) and the time it has taken.
std::string FormatProgress(const ProgressState& state, int width = 24);

class ProgressDisplay {
 public:
  struct Options {
    std::FILE* stream = stderr;
    bool enabled = ProgressEnabled();  // false: draw nothing; drawing also needs a terminal
    bool force = false;                // with enabled: draw on a stream that is no terminal
    double redraw_s = 0.1;             // least time between two draws, seconds
  };
  // A display of `total` `unit` (total ≤ 0: unknown) labelled `label`; it draws once work is
  // reported.
  ProgressDisplay(std::string label, std::string unit, int64_t total, Options options);
  ProgressDisplay(std::string label, std::string unit, int64_t total)
      : ProgressDisplay(std::move(label), std::move(unit), total, Options()) {}
  ~ProgressDisplay();  // End()
  ProgressDisplay(const ProgressDisplay&) = delete;
  ProgressDisplay& operator=(const ProgressDisplay&) = delete;

  // `done` of the total, `evaluations` so far (< 0: not shown). Draws when `redraw_s` has passed
  // since the last draw or the work is complete.
  void Update(int64_t done, int64_t evaluations = -1);
  // Work measured as a fraction in [0, 1] of a step named `label` ("" keeps the label); the time
  // left is the step's.
  void UpdateFraction(const std::string& label, double fraction);
  void SetLabel(const std::string& label);
  // A new step of the work: `total` `unit` labelled `label`, counted from 0 and timed from now.
  void Begin(const std::string& label, const std::string& unit, int64_t total);
  // Prints `text` and a newline above the bar (always, terminal or not) and redraws the bar.
  void Line(const std::string& text);
  // Clears the line and hands the terminal back to the display active before it, drawing
  // nothing more (before printing results to stdout on the same terminal).
  void End();
  bool drawing() const { return drawing_; }  // it draws (enabled, a terminal, not ended)

  // For ProgressAwareSink: clears the active display's line, and draws it again.
  static void SuspendActive();
  static void ResumeActive();

 private:
  void DrawLocked(bool now);
  void ClearLocked();

  Options options_;
  bool drawing_;  // guarded by mutex_ once the display exists
  ProgressState state_;
  std::chrono::steady_clock::time_point start_, step_start_, last_draw_;
  bool drawn_ = false;                   // a line of ours is on the terminal now
  bool reported_ = false;                // work was reported (the display draws from then on)
  ProgressDisplay* previous_ = nullptr;  // the display active before this one
  std::mutex mutex_;
};

// An spdlog sink that writes through `inner` with the active progress display cleared for the
// line (the mains wrap their stderr sink in it).
std::shared_ptr<spdlog::sinks::sink> ProgressAwareSink(std::shared_ptr<spdlog::sinks::sink> inner);

}  // namespace scape
