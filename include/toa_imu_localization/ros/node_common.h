/// @file node_common.h
/// @brief Small pieces the nodes share: stamps and header sequence bookkeeping.
#pragma once

#include <ros/time.h>

#include <cstdint>
#include <cstddef>

namespace til {
namespace ros_layer {

ros::Time stampOf(double t_s);
double msSince(const ros::WallTime& t);

/// Header sequence bookkeeping: messages received and the gaps (dropped messages upstream or in the queue).
struct SeqCounter {
  size_t messages = 0, gaps = 0;
  uint32_t last = 0;
  bool have = false;
  void add(uint32_t seq) {
    ++messages;
    if (have && seq > last + 1) gaps += seq - last - 1;
    last = seq;
    have = true;
  }
};

}  // namespace ros_layer
}  // namespace til
