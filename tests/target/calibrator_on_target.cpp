// calibrator_on_target.cpp - the on-device calibrator (core::Calibrator) on the Cortex-M4F under
// QEMU: fed the 100 Hz stream of cases.hpp (kStreamSamples samples, add_sample then step() once
// per sample, as a control loop would), with every call's instructions counted (-icount shift=6)
// and the stack painted. Prints the costs, the final calibration and quality, and the buffer of
// the fit that gave it; host_reference compares them with the host's run of the same stream and
// with the host's double ML fit on that buffer.
#include <cstdint>

#include "cases.hpp"
#include "magcal/core/calibrator.hpp"
#include "target_support.h"

namespace {

namespace core = magcal::core;
namespace target = magcal::target;
using V3 = core::Vector3<float>;

core::Calibrator g_calibrator;
// The buffer of the last fit whose calibration was accepted (frozen while that fit ran, so it is
// what the fit saw).
core::BufferedSample g_buffer[core::Calibrator::kSlots];
int g_buffered = 0;
std::uint32_t g_overhead_ticks = 0;

// The worst call but the first (which may build tables: reported apart), its stack, the mean.
struct Worst {
  std::uint32_t first = 0, first_stack = 0;
  std::uint32_t instructions = 0, stack = 0;
  std::uint32_t second = 0;      // the next worst
  std::uint32_t worst_call = 0;  // its index among the calls
  std::uint32_t over_limit = 0;  // calls above `limit` instructions
  std::uint32_t limit = 0xFFFFFFFFu;
  std::uint64_t total = 0;
  std::uint32_t calls = 0;
  void add(std::uint32_t i, std::uint32_t s) {
    if (calls == 0) {
      first = i;
      first_stack = s;
      ++calls;
      return;
    }
    if (i > instructions) {
      second = instructions;
      instructions = i;
      worst_call = calls;
    } else if (i > second) {
      second = i;
    }
    if (i > limit) ++over_limit;
    if (s > stack) stack = s;
    total += i;
    ++calls;
  }
};

template <typename F>
void measure(Worst* worst, std::uint32_t* instructions_out, F&& f) {
  target_stack_paint();
  const std::uint32_t base = target_stack_depth();
  const std::uint32_t t0 = target_counter_ticks();
  f();
  const std::uint32_t t1 = target_counter_ticks();
  const std::uint32_t instructions = target_ticks_to_instructions(t1 - t0 - g_overhead_ticks);
  worst->add(instructions, target_stack_used() - base);
  if (instructions_out != nullptr) *instructions_out = instructions;
}

void print_worst(const char* key, const Worst& w) {
  target_printf("instructions %s %lu\n", key, static_cast<unsigned long>(w.instructions));
  target_printf("stack %s %lu\n", key, static_cast<unsigned long>(w.stack));
  target_printf("mean %s %lu\n", key,
                static_cast<unsigned long>(w.calls > 1 ? w.total / (w.calls - 1) : 0u));
  target_printf("worst %s call %lu, next worst %lu, %lu calls above %lu of %lu\n", key,
                static_cast<unsigned long>(w.worst_call), static_cast<unsigned long>(w.second),
                static_cast<unsigned long>(w.over_limit), static_cast<unsigned long>(w.limit),
                static_cast<unsigned long>(w.calls));
  target_printf("instructions %s_first %lu\n", key, static_cast<unsigned long>(w.first));
  target_printf("stack %s_first %lu\n", key, static_cast<unsigned long>(w.first_stack));
}

}  // namespace

int main() {
  target_counter_start();
  {
    const std::uint32_t t0 = target_counter_ticks();
    const std::uint32_t t1 = target_counter_ticks();
    g_overhead_ticks = t1 - t0;
  }
  target_printf("sizeof_calibrator %lu\n", static_cast<unsigned long>(sizeof(core::Calibrator)));
  g_calibrator.reset(core::CalibratorSettings{});
  target::TumbleStream stream(target::kStreamSeed);
  Worst add, step, fit;
  add.limit = 500;  // the aims of docs/embedded.md
  step.limit = 20000;
  std::uint32_t fit_instructions = 0;  // the running fit's slices so far
  for (int i = 0; i < target::kStreamSamples; ++i) {
    const V3 m = stream.next<float>();
    measure(&add, nullptr,
            [&] { g_calibrator.add_sample(m, static_cast<std::uint32_t>(i) * 10u); });
    core::StepResult r = core::StepResult::kIdle;
    std::uint32_t slice = 0;
    measure(&step, &slice, [&] { r = g_calibrator.step(); });
    if (r != core::StepResult::kIdle) fit_instructions += slice;
    if (r == core::StepResult::kAccepted || r == core::StepResult::kKept ||
        r == core::StepResult::kRefused) {
      fit.add(fit_instructions, 0);
      if (r == core::StepResult::kAccepted) {
        g_buffered = g_calibrator.export_buffer(g_buffer, core::Calibrator::kSlots);
      }
      target_printf("fit_end %d %d %lu\n", i, static_cast<int>(r),
                    static_cast<unsigned long>(fit_instructions));
      fit_instructions = 0;
    }
  }
  print_worst("add_sample", add);
  print_worst("step", step);
  target_printf(
      "instructions fit_complete %lu\n",
      static_cast<unsigned long>(fit.instructions > fit.first ? fit.instructions : fit.first));

  const core::CalibratorQuality& q = g_calibrator.quality();
  target_printf("quality %d %d %lu %lu %d %d\n", q.valid ? 1 : 0, static_cast<int>(q.model),
                static_cast<unsigned long>(q.fits), static_cast<unsigned long>(q.accepted),
                q.fit_samples, q.fit_cells);
  const core::Calibration<float>& c = g_calibrator.calibration();
  char line[256];
  int at = snprintf(line, sizeof line, "calibrator");
  for (int k = 0; k < 3; ++k) {
    at += snprintf(line + at, sizeof line - static_cast<unsigned>(at), " %.9g",
                   static_cast<double>(c.hard_iron[k]));
  }
  for (int k = 0; k < 9; ++k) {
    at += snprintf(line + at, sizeof line - static_cast<unsigned>(at), " %.9g",
                   static_cast<double>(c.soft_iron(k / 3, k % 3)));
  }
  snprintf(line + at, sizeof line - static_cast<unsigned>(at), " %.9g\n",
           static_cast<double>(c.field_strength));
  target_write(line);
  target_printf("buffered %d\n", g_buffered);
  for (int i = 0; i < g_buffered; ++i) {
    target_printf("buffer%d %.9g %.9g %.9g\n", i, static_cast<double>(g_buffer[i].m_raw.x()),
                  static_cast<double>(g_buffer[i].m_raw.y()),
                  static_cast<double>(g_buffer[i].m_raw.z()));
  }
  target_write("done\n");
  return 0;
}
