#include "core/util/progress.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace scape {
namespace {

using Clock = std::chrono::steady_clock;

// The display on the terminal now; changed under g_active_mutex, which a display's destructor
// and SuspendActive/ResumeActive hold before the display's own mutex (never the other way).
std::mutex g_active_mutex;
std::atomic<ProgressDisplay*> g_active{nullptr};
// True while a log line is being written: no display draws then.
std::atomic<bool> g_suspended{false};

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

std::string Duration(double s) {
  const int64_t t = static_cast<int64_t>(std::lround(std::max(0.0, s)));
  if (t >= 3600) return absl::StrFormat("%d:%02d:%02d", t / 3600, t / 60 % 60, t % 60);
  return absl::StrFormat("%d:%02d", t / 60, t % 60);
}

class SinkWithProgress final : public spdlog::sinks::sink {
 public:
  explicit SinkWithProgress(std::shared_ptr<spdlog::sinks::sink> inner)
      : inner_(std::move(inner)) {}
  void log(const spdlog::details::log_msg& msg) override {
    ProgressDisplay::SuspendActive();
    inner_->log(msg);
    inner_->flush();
    ProgressDisplay::ResumeActive();
  }
  void flush() override { inner_->flush(); }
  void set_pattern(const std::string& pattern) override { inner_->set_pattern(pattern); }
  void set_formatter(std::unique_ptr<spdlog::formatter> formatter) override {
    inner_->set_formatter(std::move(formatter));
  }

 private:
  std::shared_ptr<spdlog::sinks::sink> inner_;
};

}  // namespace

std::atomic<bool> g_progress_enabled{true};

void EnableProgress(bool on) { g_progress_enabled = on; }
bool ProgressEnabled() { return g_progress_enabled; }

bool IsTerminal(std::FILE* stream) { return stream != nullptr && isatty(fileno(stream)) == 1; }

std::string FormatProgress(const ProgressState& s, int width) {
  double f = s.fraction;
  if (f < 0 && s.total > 0) f = static_cast<double>(s.done) / static_cast<double>(s.total);
  std::string line = s.label;
  if (f >= 0) {
    f = std::clamp(f, 0.0, 1.0);
    const int filled = static_cast<int>(std::floor(width * f));
    absl::StrAppend(&line, line.empty() ? "" : " ", "[", std::string(filled, '#'),
                    std::string(width - filled, '-'), "]");
  }
  if (s.fraction >= 0) {
    absl::StrAppendFormat(&line, " %3d%%", static_cast<int>(std::floor(100 * f)));
  } else if (s.total > 0) {
    absl::StrAppendFormat(&line, " %d/%d %s", s.done, s.total, s.unit);
  } else if (!s.unit.empty()) {
    absl::StrAppendFormat(&line, " %d %s", s.done, s.unit);
  }
  if (s.evaluations >= 0 && s.elapsed_s > 0)
    absl::StrAppendFormat(&line, "  %.0f evaluations/s", s.evaluations / s.elapsed_s);
  if (f > 0 && f < 1) absl::StrAppend(&line, "  ", Duration(s.elapsed_s * (1 - f) / f), " left");
  if (f >= 1) absl::StrAppend(&line, "  ", Duration(s.elapsed_s), " in all");
  if (f < 0 && s.elapsed_s > 0) absl::StrAppend(&line, "  ", Duration(s.elapsed_s));
  return line;
}

ProgressDisplay::ProgressDisplay(std::string label, std::string unit, int64_t total,
                                 Options options)
    : options_(options),
      drawing_(options.enabled && (options.force || IsTerminal(options.stream))),
      start_(Clock::now()),
      step_start_(start_),
      last_draw_(start_) {
  state_.label = std::move(label);
  state_.unit = std::move(unit);
  state_.total = total;
  if (!drawing_) return;
  std::lock_guard<std::mutex> active(g_active_mutex);
  previous_ = g_active.load();
  if (previous_ != nullptr) {
    std::lock_guard<std::mutex> lock(previous_->mutex_);
    previous_->ClearLocked();
  }
  g_active = this;
}

ProgressDisplay::~ProgressDisplay() { End(); }

void ProgressDisplay::End() {
  std::lock_guard<std::mutex> active(g_active_mutex);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!drawing_) return;
    ClearLocked();
    drawing_ = false;
  }
  if (g_active == this) {
    g_active = previous_;
  } else {
    // Ended before a display made after it: that one hands the terminal to this one's previous.
    for (ProgressDisplay* d = g_active; d != nullptr; d = d->previous_)
      if (d->previous_ == this) d->previous_ = previous_;
  }
  if (previous_ != nullptr && g_active == previous_) {
    std::lock_guard<std::mutex> lock(previous_->mutex_);
    previous_->DrawLocked(true);
  }
}

void ProgressDisplay::Update(int64_t done, int64_t evaluations) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!drawing_) return;
  state_.done = done;
  state_.fraction = -1;
  state_.evaluations = evaluations;
  reported_ = true;
  DrawLocked(state_.total > 0 && done >= state_.total);
}

void ProgressDisplay::UpdateFraction(const std::string& label, double fraction) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!drawing_) return;
  const Clock::time_point now = Clock::now();
  if (!label.empty() && label != state_.label) {
    state_.label = label;
    step_start_ = now;
  }
  state_.fraction = std::clamp(fraction, 0.0, 1.0);
  state_.elapsed_s = Seconds(now - step_start_);
  reported_ = true;
  DrawLocked(fraction >= 1);
}

void ProgressDisplay::SetLabel(const std::string& label) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!drawing_) return;
  state_.label = label;
  DrawLocked(true);
}

void ProgressDisplay::Begin(const std::string& label, const std::string& unit, int64_t total) {
  std::lock_guard<std::mutex> lock(mutex_);
  state_ = ProgressState();
  state_.label = label;
  state_.unit = unit;
  state_.total = total;
  start_ = step_start_ = Clock::now();
  reported_ = true;
  DrawLocked(true);
}

void ProgressDisplay::Line(const std::string& text) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (drawing_) ClearLocked();
  std::fprintf(options_.stream, "%s\n", text.c_str());
  if (drawing_) DrawLocked(true);
  std::fflush(options_.stream);
}

void ProgressDisplay::DrawLocked(bool now) {
  if (!drawing_ || !reported_ || g_suspended || g_active.load() != this) return;
  const Clock::time_point t = Clock::now();
  if (!now && drawn_ && Seconds(t - last_draw_) < options_.redraw_s) return;
  last_draw_ = t;
  if (state_.fraction < 0) state_.elapsed_s = Seconds(t - start_);
  std::string line = FormatProgress(state_);
  // Within an outer display (displays lock newer before older): its label and count first.
  for (ProgressDisplay* d = previous_; d != nullptr; d = d->previous_) {
    std::lock_guard<std::mutex> lock(d->mutex_);
    ProgressState outer = d->state_;
    outer.evaluations = -1;
    outer.elapsed_s = 0;  // no time of its own
    std::string head = outer.label;
    if (outer.total > 0) absl::StrAppendFormat(&head, " %d/%d", outer.done, outer.total);
    line = absl::StrCat(head, " > ", line);
  }
  std::fprintf(options_.stream, "\r%s\033[K", line.c_str());
  std::fflush(options_.stream);
  drawn_ = true;
}

void ProgressDisplay::ClearLocked() {
  if (!drawn_) return;
  std::fprintf(options_.stream, "\r\033[K");
  std::fflush(options_.stream);
  drawn_ = false;
}

void ProgressDisplay::SuspendActive() {
  g_active_mutex.lock();
  ProgressDisplay* d = g_active.load();
  if (d == nullptr) return;
  std::lock_guard<std::mutex> lock(d->mutex_);
  d->ClearLocked();
  g_suspended = true;
}

void ProgressDisplay::ResumeActive() {
  ProgressDisplay* d = g_active.load();
  if (d != nullptr) {
    std::lock_guard<std::mutex> lock(d->mutex_);
    g_suspended = false;
    d->DrawLocked(true);
  }
  g_active_mutex.unlock();
}

std::shared_ptr<spdlog::sinks::sink> ProgressAwareSink(std::shared_ptr<spdlog::sinks::sink> inner) {
  return std::make_shared<SinkWithProgress>(std::move(inner));
}

}  // namespace scape
