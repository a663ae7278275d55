/// @file incremental_hash_map.h
/// @brief A hash map that grows without a long insert. std::unordered_map rehashes every entry in the one insert
///        that fills its table: for the full smoother's variables that is 44 ms at 28,000 nodes of a 1 h flight,
///        and it doubles with the flight. Here, when the table is full, a table reserved for twice the entries
///        takes the new inserts and two old entries move over with each insert (their nodes relinked, not
///        copied), so the old table is empty before the new one is full; a lookup looks in both meanwhile.
///        (Incremental rehashing, as in Redis's dict: https://redis.io/docs/latest/develop/reference/ .)
///        Growing costs an insert the allocation of the new bucket array only. The order of iteration is
///        unspecified, as std::unordered_map's.
#pragma once

#include <cstddef>
#include <iterator>
#include <stdexcept>
#include <unordered_map>
#include <utility>

namespace til {

template <class K, class V, class Hash = std::hash<K>>
class IncrementalHashMap {
  using Map = std::unordered_map<K, V, Hash>;

 public:
  using value_type = typename Map::value_type;

  /// Forward iteration over both tables (the new one first).
  class const_iterator {
   public:
    using iterator_category = std::forward_iterator_tag;
    using value_type = typename Map::value_type;
    using difference_type = std::ptrdiff_t;
    using pointer = const value_type*;
    using reference = const value_type&;
    reference operator*() const { return *it_; }
    pointer operator->() const { return &*it_; }
    const_iterator& operator++() {
      ++it_;
      skip();
      return *this;
    }
    bool operator==(const const_iterator& o) const { return in_old_ == o.in_old_ && it_ == o.it_; }
    bool operator!=(const const_iterator& o) const { return !(*this == o); }

   private:
    friend class IncrementalHashMap;
    const_iterator(const IncrementalHashMap* m, bool in_old, typename Map::const_iterator it) : m_(m), in_old_(in_old), it_(it) {
      skip();
    }
    void skip() {
      if (!in_old_ && it_ == m_->cur_.end()) {
        in_old_ = true;
        it_ = m_->old_.begin();
      }
    }
    const IncrementalHashMap* m_;
    bool in_old_;
    typename Map::const_iterator it_;
  };

  size_t size() const { return cur_.size() + old_.size(); }
  bool empty() const { return size() == 0; }
  size_t count(const K& k) const { return cur_.count(k) + old_.count(k); }
  /// The value of k, or nullptr.
  const V* find(const K& k) const {
    auto it = cur_.find(k);
    if (it != cur_.end()) return &it->second;
    it = old_.find(k);
    return it != old_.end() ? &it->second : nullptr;
  }
  V* find(const K& k) { return const_cast<V*>(static_cast<const IncrementalHashMap*>(this)->find(k)); }
  /// Throws std::out_of_range when k is absent.
  const V& at(const K& k) const {
    const V* v = find(k);
    if (!v) throw std::out_of_range("IncrementalHashMap::at: no such key");
    return *v;
  }
  V& at(const K& k) { return const_cast<V&>(static_cast<const IncrementalHashMap*>(this)->at(k)); }
  /// Inserts (k, v) unless k is present; true if inserted.
  bool emplace(const K& k, const V& v) {
    if (find(k)) return false;
    grow();
    cur_.emplace(k, v);
    step();
    return true;
  }
  /// Inserts or overwrites.
  void set(const K& k, const V& v) {
    if (V* there = find(k)) {
      *there = v;
      return;
    }
    emplace(k, v);
  }
  size_t erase(const K& k) { return cur_.erase(k) + old_.erase(k); }
  void clear() {
    cur_.clear();
    Map().swap(old_);
  }
  const_iterator begin() const { return const_iterator(this, false, cur_.begin()); }
  const_iterator end() const { return const_iterator(this, true, old_.end()); }

  /// For the tests: the buckets and entries of the table that takes the inserts, and the entries still to move.
  size_t tableBuckets() const { return cur_.bucket_count(); }
  size_t tableSize() const { return cur_.size(); }
  size_t toMove() const { return old_.size(); }

 private:
  // Before an insert: when the table is full and nothing is left to move, a new one for twice the entries.
  void grow() {
    if (!old_.empty() || double(cur_.size() + 1) <= double(cur_.bucket_count()) * double(cur_.max_load_factor())) return;
    old_.swap(cur_);
    cur_.reserve(2 * old_.size() + 8);
  }
  // After an insert: two old entries move over (twice the inserts' rate: the old table empties after half as many
  // inserts as it holds, long before the new one, reserved for twice, fills).
  void step() {
    for (int i = 0; i < 2 && !old_.empty(); ++i) cur_.insert(old_.extract(old_.begin()));
    if (old_.empty() && old_.bucket_count() > 1) Map().swap(old_);  // its bucket array freed
  }
  Map cur_, old_;
};

}  // namespace til
