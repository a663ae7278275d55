/// @file worker_pool.cpp
#include "toa_imu_localization/common/worker_pool.h"

#include <algorithm>

namespace til {

WorkerPool::WorkerPool(int threads) {
  const int n = threads > 0 ? threads : std::max(1, int(std::thread::hardware_concurrency()));
  for (int i = 1; i < n; ++i) workers_.emplace_back([this] { work(); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(m_);
    stop_ = true;
  }
  wake_.notify_all();
  for (auto& t : workers_) t.join();
}

bool WorkerPool::runOne(std::unique_lock<std::mutex>& lock) {
  if (!f_ || next_ >= n_) return false;
  const size_t i = next_++;
  ++running_;
  const auto* f = f_;
  lock.unlock();
  (*f)(i);
  lock.lock();
  if (--running_ == 0 && next_ >= n_) done_.notify_all();
  return true;
}

void WorkerPool::work() {
  std::unique_lock<std::mutex> lock(m_);
  unsigned long seen = 0;
  for (;;) {
    wake_.wait(lock, [&] { return stop_ || (loop_ != seen && f_ && next_ < n_); });
    if (stop_) return;
    while (runOne(lock)) {
    }
    seen = loop_;
  }
}

void WorkerPool::run(size_t n, const std::function<void(size_t)>& f) {
  if (n == 0) return;
  if (workers_.empty() || n == 1) {
    for (size_t i = 0; i < n; ++i) f(i);
    return;
  }
  std::unique_lock<std::mutex> lock(m_);
  f_ = &f;
  n_ = n;
  next_ = 0;
  ++loop_;
  wake_.notify_all();
  while (runOne(lock)) {
  }
  done_.wait(lock, [&] { return running_ == 0 && next_ >= n_; });
  f_ = nullptr;
}

}  // namespace til
