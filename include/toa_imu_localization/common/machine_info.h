/// @file machine_info.h
/// @brief What a benchmark or sweep reports about the machine it ran on (Linux: /proc, uname, getrusage). No ROS.
#pragma once

#include <string>

namespace til {

struct MachineInfo {
  std::string cpu;        ///< /proc/cpuinfo "model name"
  unsigned logical_cpus = 0;
  std::string kernel;     ///< sysname release machine
  std::string os;         ///< /etc/os-release PRETTY_NAME
  std::string memory;     ///< /proc/meminfo MemTotal, as written there ("16318300 kB")
  std::string compiler;   ///< the compiler that built this library
  std::string build;      ///< "Release (NDEBUG)" or "assertions on (not a Release build)"
};
/// Fields that cannot be read are empty.
MachineInfo machineInfo();

/// The first line of /proc/loadavg ("" if unreadable).
std::string loadAverage();

/// CPU seconds (user + system) this process has used so far, all threads.
double processCpuSeconds();

/// The peak resident memory of this process so far [kB] (getrusage ru_maxrss).
long processMaxRssKb();

/// The current UTC time as 2026-01-31T12:00:00Z.
std::string nowIsoUtc();

}  // namespace til
