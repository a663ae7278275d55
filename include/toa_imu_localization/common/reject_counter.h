/// @file reject_counter.h
/// @brief Counts rejected inputs by reason and decides which rejections are worth a log line (rate limiting).
#pragma once

#include <map>
#include <string>

namespace til {

class RejectCounter {
 public:
  /// Count one rejection; returns true when this occurrence should be logged: the 1st, 2nd, ..., 5th, then
  /// every power of ten (10th, 100th, ...), so a flood of bad input costs a handful of lines.
  bool add(const std::string& reason) {
    const size_t n = ++counts_[reason];
    if (n <= 5) return true;
    size_t p = 10;
    while (p < n) p *= 10;
    return p == n;
  }
  size_t count(const std::string& reason) const {
    auto it = counts_.find(reason);
    return it == counts_.end() ? 0 : it->second;
  }
  size_t total() const {
    size_t t = 0;
    for (const auto& kv : counts_) t += kv.second;
    return t;
  }
  const std::map<std::string, size_t>& counts() const { return counts_; }
  void clear() { counts_.clear(); }

 private:
  std::map<std::string, size_t> counts_;
};

}  // namespace til
