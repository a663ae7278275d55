// IncrementalHashMap against std::unordered_map, and its growth: no insert rehashes a table that holds entries.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <unordered_map>
#include <utility>
#include <vector>

#include "toa_imu_localization/common/incremental_hash_map.h"

using til::IncrementalHashMap;

TEST(IncrementalHashMap, HoldsWhatAnUnorderedMapHoldsUnderRandomInsertsSetsAndErases) {
  IncrementalHashMap<std::uint64_t, int> m;
  std::unordered_map<std::uint64_t, int> ref;
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::uint64_t> key(0, 20000);  // keys repeat: sets and erases hit present ones
  std::uniform_int_distribution<int> op(0, 9);
  for (int i = 0; i < 200000; ++i) {
    const std::uint64_t k = key(rng);
    const int o = op(rng);
    if (o < 5) {
      EXPECT_EQ(m.emplace(k, i), ref.emplace(k, i).second);
    } else if (o < 7) {
      m.set(k, i);
      ref[k] = i;
    } else if (o < 9) {
      EXPECT_EQ(m.erase(k), ref.erase(k));
    } else {
      const int* v = m.find(k);
      const auto it = ref.find(k);
      ASSERT_EQ(v != nullptr, it != ref.end());
      if (v) EXPECT_EQ(*v, it->second);
    }
    ASSERT_EQ(m.size(), ref.size());
    if (i % 20000 == 0) {  // iteration visits each entry once
      std::vector<std::pair<std::uint64_t, int>> a(m.begin(), m.end()), b(ref.begin(), ref.end());
      std::sort(a.begin(), a.end());
      std::sort(b.begin(), b.end());
      EXPECT_EQ(a, b);
    }
  }
  EXPECT_THROW(m.at(20001), std::out_of_range);
  m.clear();
  EXPECT_TRUE(m.empty());
  EXPECT_EQ(m.begin(), m.end());
}

TEST(IncrementalHashMap, GrowsWithoutRehashingAFilledTableInOneInsert) {
  // 300,000 inserts (a 1 h flight's smoother holds about 108,000 variables). Whenever the table that takes the
  // inserts changes its bucket count, it holds no more than what that very insert put in it (the new entry and
  // the two moved over), and no insert moves more than two entries: each insert's work is bounded, not O(n).
  IncrementalHashMap<std::uint64_t, int> m;
  size_t buckets = m.tableBuckets(), to_move = 0, switches = 0, bad_switch = 0, over_two = 0, most_to_move = 0;
  for (int i = 0; i < 300000; ++i) {
    ASSERT_TRUE(m.emplace(std::uint64_t(i) * 2654435761u, i));
    if (m.tableBuckets() != buckets) {
      ++switches;
      bad_switch += m.tableSize() > 3;
      buckets = m.tableBuckets();
    } else {
      over_two += to_move > m.toMove() + 2;
    }
    to_move = m.toMove();
    most_to_move = std::max(most_to_move, to_move);
  }
  EXPECT_GE(switches, 10u);  // it did grow, many times
  EXPECT_EQ(bad_switch, 0u);
  EXPECT_EQ(over_two, 0u);
  EXPECT_GT(most_to_move, 100000u);  // the last growth left most entries to move, a few at a time
  for (int i = 0; i < 300000; ++i) ASSERT_EQ(m.at(std::uint64_t(i) * 2654435761u), i);
}
