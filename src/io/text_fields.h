/// @file text_fields.h
/// @brief What the dataset readers share (io/ only, not installed): splitting CSV / TUM lines into fields, parsing
///        them with the file and line in every error, and the line loop over a TextInput.
#pragma once

#include <array>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "toa_imu_localization/io/dataset_io.h"

namespace til {
namespace io_detail {

namespace fs = std::filesystem;

inline constexpr int64_t kNsPerS = 1000000000LL;

inline std::string where(const std::string& path, size_t line) { return path + ":" + std::to_string(line) + ": "; }

inline std::ifstream openForRead(const std::string& path) {
  if (fs::is_directory(path)) throw DatasetError(path + ": is a directory, expected a file");
  std::ifstream in(path);
  if (!in) throw DatasetError(path + ": cannot open for reading");
  return in;
}

inline std::string_view trim(std::string_view s) {
  const char* ws = " \t\r\n";
  const size_t b = s.find_first_not_of(ws);
  if (b == std::string_view::npos) return {};
  const size_t e = s.find_last_not_of(ws);
  return s.substr(b, e - b + 1);
}

/// Split on commas (ASL) or on runs of blanks (TUM); empty fields between commas are kept so they get reported.
inline std::vector<std::string_view> splitFields(std::string_view line, bool comma) {
  std::vector<std::string_view> out;
  if (comma) {
    size_t start = 0;
    while (true) {
      const size_t pos = line.find(',', start);
      out.push_back(trim(line.substr(start, pos == std::string_view::npos ? std::string_view::npos : pos - start)));
      if (pos == std::string_view::npos) break;
      start = pos + 1;
    }
  } else {
    size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == ',' || line[i] == '\r')) ++i;
      if (i >= line.size()) break;
      size_t j = i;
      while (j < line.size() && line[j] != ' ' && line[j] != '\t' && line[j] != ',' && line[j] != '\r') ++j;
      out.push_back(line.substr(i, j - i));
      i = j;
    }
  }
  return out;
}

inline int64_t parseNs(std::string_view f, const std::string& path, size_t line) {
  int64_t v = 0;
  const auto r = std::from_chars(f.data(), f.data() + f.size(), v);
  if (f.empty() || r.ec != std::errc() || r.ptr != f.data() + f.size())
    throw DatasetError(where(path, line) + "timestamp '" + std::string(f) + "' is not an integer number of ns");
  return v;
}

inline double parseDouble(std::string_view f, const std::string& path, size_t line, const char* what) {
  // strtod needs a terminated string; fields are short.
  const std::string s(f);
  char* end = nullptr;
  const double v = s.empty() ? 0.0 : std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || !std::isfinite(v))
    throw DatasetError(where(path, line) + what + " '" + s + "' is not a finite number");
  return v;
}

inline Quat makeUnitQuat(double w, double x, double y, double z, const std::string& path, size_t line) {
  Quat q(w, x, y, z);
  const double n = q.norm();
  // Files store 6 decimals, so |q| is 1 to ~1e-6; anything far off is a wrong column, not rounding.
  if (!(n > 0.5 && n < 1.5))
    throw DatasetError(where(path, line) + "quaternion norm " + std::to_string(n) + " is not close to 1");
  q.coeffs() /= n;
  return q;
}

/// Calls fn(fields, line_number) for every data line; '#' lines and blank lines are skipped.
template <typename Fn>
void forEachDataLine(TextInput src, bool comma, Fn fn) {
  std::string line;
  size_t n = 0;
  while (std::getline(src.in, line)) {
    ++n;
    const std::string_view t = trim(line);
    if (t.empty() || t.front() == '#') continue;
    if (n == 1 && std::isalpha(static_cast<unsigned char>(t.front()))) continue;  // header without '#'
    fn(splitFields(t, comma), n);
  }
  if (src.in.bad()) throw DatasetError(src.name + ": read error");
}

/// Opens path and calls read(TextInput) on it: every file reader is its TextInput reader.
template <typename Read>
auto withFile(const std::string& path, Read read) {
  std::ifstream f = openForRead(path);
  return read(TextInput{f, path});
}

inline void requireFields(const std::vector<std::string_view>& f, size_t min, size_t max, const std::string& path,
                   size_t line) {
  if (f.size() < min || f.size() > max) {
    const std::string expect = min == max ? std::to_string(min) : std::to_string(min) + " or more";
    throw DatasetError(where(path, line) + "expected " + expect + " fields, found " + std::to_string(f.size()));
  }
}

/// Shortest decimal text that reads back to exactly the same double (more than 9 significant digits when needed).
inline std::string fmtExact(double v) {
  std::array<char, 64> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), r.ptr);
}

/// The readers of a UTIL folder's imu.csv and gt_pose.csv (util_uwb_io.cpp), also used by loadDataset.
std::vector<ImuSample> readUtilImuCsv(TextInput src);
Trajectory readUtilGroundTruthCsv(TextInput src, double latency_s);

}  // namespace io_detail
}  // namespace til
