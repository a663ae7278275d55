// til::WorkerPool: every iteration of a loop runs exactly once, over the workers and the calling thread, loop after
// loop; a loop returns only when all its iterations have returned; one thread runs everything in the caller.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

#include "toa_imu_localization/common/worker_pool.h"

using til::WorkerPool;

TEST(WorkerPool, RunsEveryIterationOnceLoopAfterLoop) {
  for (const int threads : {1, 2, 3, 8}) {
    WorkerPool pool(threads);
    EXPECT_EQ(pool.threads(), threads);
    for (size_t n : {size_t(0), size_t(1), size_t(2), size_t(7), size_t(64)}) {
      for (int loop = 0; loop < 50; ++loop) {
        std::vector<std::atomic<int>> hits(n);
        for (auto& h : hits) h = 0;
        pool.run(n, [&](size_t i) { hits[i].fetch_add(1); });
        // run() returned: every iteration has run, once.
        for (size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << threads << " " << n << " " << i;
      }
    }
  }
}

TEST(WorkerPool, OneThreadRunsInTheCaller) {
  WorkerPool pool(1);
  const auto me = std::this_thread::get_id();
  bool elsewhere = false;
  pool.run(16, [&](size_t) { elsewhere |= std::this_thread::get_id() != me; });
  EXPECT_FALSE(elsewhere);
}

TEST(WorkerPool, ZeroMeansOnePerCpu) {
  WorkerPool pool(0);
  EXPECT_EQ(pool.threads(), std::max(1, int(std::thread::hardware_concurrency())));
}
