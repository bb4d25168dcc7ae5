// magcal/io/thread_runner.hpp - a core::TaskRunner on std::thread, for the desktop tier.
//
// Each run() executes task 0 in the calling thread and the others on threads started for that run
// (a pass over 1e6 samples takes tens of milliseconds; starting a thread, tens of microseconds).
#pragma once

#include <algorithm>
#include <thread>
#include <vector>

#include "magcal/core/task_runner.hpp"

namespace magcal::io {

class ThreadRunner {
 public:
  /// threads = 0: one per hardware thread.
  explicit ThreadRunner(unsigned threads = 0) {
    const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
    runner_.max_tasks =
        static_cast<int>(std::min<unsigned>(threads ? threads : hw, core::TaskRunner::kMaxTasks));
    runner_.self = this;
    runner_.run = [](void*, int count, void (*task)(void*, int), void* context) {
      std::vector<std::thread> workers;
      workers.reserve(static_cast<std::size_t>(count > 0 ? count - 1 : 0));
      for (int i = 1; i < count; ++i) workers.emplace_back(task, context, i);
      if (count > 0) task(context, 0);
      for (auto& w : workers) w.join();
    };
  }
  ThreadRunner(const ThreadRunner&) = delete;
  ThreadRunner& operator=(const ThreadRunner&) = delete;

  const core::TaskRunner* get() const { return &runner_; }

 private:
  core::TaskRunner runner_;
};

}  // namespace magcal::io
