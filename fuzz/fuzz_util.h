/// @file fuzz_util.h
/// @brief Shared by the libFuzzer harnesses: a byte reader that turns the input into numbers, including NaN, Inf,
///        denormals and huge values.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>

namespace til {
namespace fuzz {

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

/// One of options, chosen by the next byte (0, the seeds' byte: the first).
template <typename T, size_t N>
T pick(Bytes& in, const T (&options)[N]) {
  return options[in.u8() % N];
}

}  // namespace fuzz
}  // namespace til
