/// @file machine_info.cpp
/// @brief Machine description from /proc, uname and getrusage.
#include "toa_imu_localization/common/machine_info.h"

#include <sys/resource.h>
#include <sys/utsname.h>

#include <algorithm>
#include <ctime>
#include <fstream>
#include <thread>

namespace til {

namespace {

// The value after the first ':' of the first line of path starting with key, blanks trimmed ("" if none).
std::string firstLineWith(const std::string& path, const std::string& key) {
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key, 0) == 0) {
      const auto c = line.find(':');
      std::string v = c == std::string::npos ? line : line.substr(c + 1);
      v.erase(0, v.find_first_not_of(" \t"));
      return v;
    }
  return "";
}

}  // namespace

MachineInfo machineInfo() {
  MachineInfo m;
  utsname u{};
  if (uname(&u) == 0) m.kernel = std::string(u.sysname) + " " + u.release + " " + u.machine;
  m.os = firstLineWith("/etc/os-release", "PRETTY_NAME=");
  if (m.os.rfind("PRETTY_NAME=", 0) == 0) m.os = m.os.substr(12);
  m.os.erase(std::remove(m.os.begin(), m.os.end(), '"'), m.os.end());
  m.cpu = firstLineWith("/proc/cpuinfo", "model name");
  m.logical_cpus = std::thread::hardware_concurrency();
  m.memory = firstLineWith("/proc/meminfo", "MemTotal");
  m.compiler = __VERSION__;
#ifdef NDEBUG
  m.build = "Release (NDEBUG)";
#else
  m.build = "assertions on (not a Release build)";
#endif
  return m;
}

std::string loadAverage() {
  std::ifstream f("/proc/loadavg");
  std::string s;
  std::getline(f, s);
  return s;
}

double processCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

long processMaxRssKb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return long(u.ru_maxrss);
}

std::string nowIsoUtc() {
  char b[64];
  const std::time_t t = std::time(nullptr);
  std::strftime(b, sizeof b, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return b;
}

}  // namespace til
