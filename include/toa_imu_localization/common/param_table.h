/// @file param_table.h
/// @brief One table of named fields per parameter struct (no ROS): the ROS parameter reader (ros/param_reader.h)
///        and the offline settings (`offline_run --set key=value`, pipeline::makeStreamEstimator) both read a
///        struct through its table, so a key has one name, one type and one place.
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "toa_imu_localization/common/types.h"

namespace til {

/// Throws std::invalid_argument "invalid <what>:" with every problem listed, if there is any.
inline void throwIfInvalid(const std::string& what, const std::vector<std::string>& problems) {
  if (problems.empty()) return;
  std::string msg = "invalid " + what + ":";
  for (const auto& s : problems) msg += "\n  - " + s;
  throw std::invalid_argument(msg);
}

class ParamTable {
 public:
  /// A number stored elsewhere in another form (e.g. gravity_mps2 -> the gravity vector).
  struct Number {
    std::function<double()> get;
    std::function<void(double)> set;
  };
  using Field = std::variant<double*, int*, bool*, std::string*, Vec3*, std::uint64_t*, Number>;

  ParamTable& add(const std::string& key, Field f) {
    fields_[key] = std::move(f);
    return *this;
  }
  /// Every field of another table (a nested struct), under the same names.
  ParamTable& add(const ParamTable& t) {
    for (const auto& kv : t.fields_) fields_[kv.first] = kv.second;
    return *this;
  }
  const std::map<std::string, Field>& fields() const { return fields_; }
  bool has(const std::string& key) const { return fields_.count(key) > 0; }

  /// Set key from text (offline settings): numbers, true/false, strings, "x,y,z" vectors. Throws
  /// std::invalid_argument naming the key on an unknown key or a value of the wrong form.
  void set(const std::string& key, const std::string& v) const {
    const auto it = fields_.find(key);
    if (it == fields_.end()) {
      std::string keys;
      for (const auto& kv : fields_) keys += " " + kv.first;
      throw std::invalid_argument("no setting '" + key + "' (settings:" + keys + ")");
    }
    auto num = [&](const std::string& s) {
      char* end = nullptr;
      const double x = std::strtod(s.c_str(), &end);
      if (s.empty() || *end != '\0' || !std::isfinite(x))
        throw std::invalid_argument("setting " + key + " needs a number, got '" + v + "'");
      return x;
    };
    auto integer = [&]() {
      const double x = num(v);
      if (x != std::floor(x)) throw std::invalid_argument("setting " + key + " needs an integer, got '" + v + "'");
      return x;
    };
    std::visit(
        [&](auto&& f) {
          using F = std::decay_t<decltype(f)>;
          if constexpr (std::is_same_v<F, double*>) *f = num(v);
          else if constexpr (std::is_same_v<F, int*>) *f = int(integer());
          else if constexpr (std::is_same_v<F, std::uint64_t*>) {
            const double x = integer();
            if (x < 0) throw std::invalid_argument("setting " + key + " must be >= 0");
            *f = std::uint64_t(x);
          } else if constexpr (std::is_same_v<F, bool*>) {
            if (v == "true" || v == "1") *f = true;
            else if (v == "false" || v == "0") *f = false;
            else throw std::invalid_argument("setting " + key + " must be true or false, got '" + v + "'");
          } else if constexpr (std::is_same_v<F, std::string*>) *f = v;
          else if constexpr (std::is_same_v<F, Vec3*>) {
            Vec3 x;
            size_t a = 0;
            for (int i = 0; i < 3; ++i) {
              const size_t b = v.find(',', a);
              if ((i < 2) != (b != std::string::npos))
                throw std::invalid_argument("setting " + key + " needs x,y,z, got '" + v + "'");
              x[i] = num(v.substr(a, b == std::string::npos ? std::string::npos : b - a));
              a = b + 1;
            }
            *f = x;
          } else f.set(num(v));
        },
        it->second);
  }

 private:
  std::map<std::string, Field> fields_;
};

}  // namespace til
