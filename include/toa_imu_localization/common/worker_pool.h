/// @file worker_pool.h
/// @brief A fixed set of worker threads that run the iterations of a loop at once: run(n, f) calls f(0) .. f(n - 1),
///        each exactly once, spread over the workers and the calling thread, and returns when all have returned.
///        The threads are started once and wait between loops, so a loop costs no thread creation (a few tens of
///        microseconds each), which matters for loops run at every estimator step.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace til {

class WorkerPool {
 public:
  /// threads: how many iterations run at once, the calling thread included (threads - 1 workers are started);
  /// 0 means one per CPU (std::thread::hardware_concurrency). 1 runs every loop in the calling thread.
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;
  /// Iterations that run at once (the calling thread included).
  int threads() const { return int(workers_.size()) + 1; }
  /// f(i) for every i in [0, n). f must not throw (catch inside it); one loop at a time.
  void run(size_t n, const std::function<void(size_t)>& f);

 private:
  void work();
  /// Takes the next iteration of the current loop and runs it; false when none is left.
  bool runOne(std::unique_lock<std::mutex>& lock);
  std::vector<std::thread> workers_;
  std::mutex m_;
  std::condition_variable wake_, done_;
  const std::function<void(size_t)>* f_ = nullptr;
  size_t n_ = 0, next_ = 0, running_ = 0;
  unsigned long loop_ = 0;
  bool stop_ = false;
};

}  // namespace til
