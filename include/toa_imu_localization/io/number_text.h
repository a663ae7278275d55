/// @file number_text.h
/// @brief Numbers as text for the output files, appended to a line buffer: std::to_chars gives the digits printf
///        gives for "%.*f" and "%.*g" (both round the exact binary value to the precision asked; the C++17
///        standard, [charconv.to.chars], specifies it as printf's conversion in the "C" locale) without printf's
///        locale and multi-precision path. A flight's IMU-rate odometry and problem files are millions of numbers.
#pragma once

#include <charconv>
#include <cstdint>
#include <string>
#include <system_error>

namespace til {
namespace io {

/// As printf("%.*f", precision, v).
inline void appendFixed(std::string& out, double v, int precision) {
  char buf[400];  // the longest %.9f of a double: 309 integer digits, a sign, a point and the decimals
  const auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::fixed, precision);
  out.append(buf, r.ec == std::errc() ? r.ptr : buf);
}

/// As printf("%.*g", precision, v) (an iostream's default notation at that precision).
inline void appendGeneral(std::string& out, double v, int precision) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::general, precision);
  out.append(buf, r.ec == std::errc() ? r.ptr : buf);
}

inline void appendInt(std::string& out, int64_t v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out.append(buf, r.ptr);
}

}  // namespace io
}  // namespace til
