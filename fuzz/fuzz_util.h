/// @file fuzz_util.h
/// @brief Shared by the libFuzzer harnesses: the input as a file (the loaders read files), and a byte reader
///        that turns the input into numbers, including NaN, Inf, denormals and huge values.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <string>

namespace til {
namespace fuzz {

/// A per-process scratch folder in memory (or /tmp) for files handed to the loaders.
inline std::string scratchDir() {
  static const std::string dir = [] {
    const char* base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
    std::string d = std::string(base) + "/til_fuzz_" + std::to_string(getpid());
    std::string cmd = "mkdir -p '" + d + "'";
    if (std::system(cmd.c_str()) != 0) std::abort();
    return d;
  }();
  return dir;
}

/// Write the bytes to dir/name and return the path.
inline std::string writeInput(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = scratchDir() + "/" + name;
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return path;
}

/// Consumes the input front to back; past its end every read gives 0.
class Bytes {
 public:
  Bytes(const uint8_t* d, size_t n) : d_(d), n_(n) {}
  bool empty() const { return i_ >= n_; }
  uint8_t u8() { return i_ < n_ ? d_[i_++] : 0; }
  uint16_t u16() { return uint16_t(u8() | (uint16_t(u8()) << 8)); }
  /// A double that is usually ordinary and sometimes extreme: the first byte picks the kind.
  double number(double scale) {
    const uint8_t kind = u8();
    switch (kind % 16) {
      case 0: {
        double v;
        uint64_t bits = 0;
        for (int k = 0; k < 8; ++k) bits |= uint64_t(u8()) << (8 * k);
        std::memcpy(&v, &bits, sizeof v);
        return v;  // any bit pattern: NaN, Inf, denormals, huge values
      }
      case 1: return 0.0;
      default: return scale * (double(int16_t(u16())) / 32768.0);
    }
  }

 private:
  const uint8_t* d_;
  size_t n_, i_ = 0;
};

}  // namespace fuzz
}  // namespace til
