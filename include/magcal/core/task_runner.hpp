// magcal/core/task_runner.hpp - how a batch fit may use more than one core without the core
// creating threads.
//
// The core never starts a thread, takes a lock or allocates. A fit that is given a TaskRunner
// splits its pass over the samples into `count` contiguous chunks, accumulates each into its own
// partial sums on the caller's stack, asks the runner to execute the chunk tasks (in any order,
// possibly concurrently), then adds the partial sums in chunk order: the result is deterministic
// for a given count. Without a runner (the default) every pass runs in the calling thread.
#pragma once

namespace magcal::core {

struct TaskRunner {
  /// Must call task(context, i) exactly once for every i in [0, count) and return when all are
  /// done.
  void (*run)(void* self, int count, void (*task)(void* context, int index),
              void* context) = nullptr;
  void* self = nullptr;
  /// How many chunks to make at most (clamped to kMaxTasks).
  int max_tasks = 1;
  static constexpr int kMaxTasks = 8;
};

}  // namespace magcal::core
