#include "toa_imu_localization/common/types.h"

namespace til {

const char* measurementTypeName(MeasurementType t) {
  switch (t) {
    case MeasurementType::kToa: return "toa";
    case MeasurementType::kPseudorange: return "pseudorange";
    case MeasurementType::kTdoa: return "tdoa";
    case MeasurementType::kRtt: return "rtt";
  }
  return "unknown";
}

bool parseMeasurementType(const std::string& name, MeasurementType* out) {
  for (MeasurementType t : {MeasurementType::kToa, MeasurementType::kPseudorange, MeasurementType::kTdoa,
                            MeasurementType::kRtt}) {
    if (name == measurementTypeName(t)) {
      *out = t;
      return true;
    }
  }
  return false;
}

std::string measurementTypeNames(MeasurementTypeSet set) {
  std::string out;
  for (MeasurementType t : {MeasurementType::kToa, MeasurementType::kPseudorange, MeasurementType::kTdoa,
                            MeasurementType::kRtt}) {
    if (!(set & measurementTypeBit(t))) continue;
    if (!out.empty()) out += ", ";
    out += measurementTypeName(t);
  }
  return out.empty() ? "none" : out;
}

}  // namespace til
