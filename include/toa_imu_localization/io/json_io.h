/// @file json_io.h
/// @brief Reading and writing the JSON files of the tools (metrics.json, timing.json, results.json, problem.json,
///        ...) through nlohmann-json, with errors that name the file. No ROS.
///
/// Files are written with nlohmann::ordered_json, so that keys keep the order the writer inserted them in; numbers
/// are printed with the shortest text that reads back to the same double, and NaN / infinity become null.
#pragma once

#include <cmath>
#include <string>

#include <nlohmann/json.hpp>

#include "toa_imu_localization/common/types.h"

namespace til {

/// The JSON value type of every file the project writes (insertion-ordered keys).
using Json = nlohmann::ordered_json;

/// A finite number, or null for NaN / infinity (what the files have always held for "no value").
inline Json jsonNumber(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

/// [x, y, z] with jsonNumber's null for a non-finite component.
inline Json jsonVec3(const Vec3& v) { return Json::array({jsonNumber(v.x()), jsonNumber(v.y()), jsonNumber(v.z())}); }

/// Text of j as written to files: two-space indentation and a final newline.
std::string jsonText(const Json& j);

/// Write j to path (parent folders created). Throws DatasetError naming the path if it cannot be written.
void writeJsonFile(const std::string& path, const Json& j);

/// Parse the JSON file at path. Throws DatasetError naming the path if it is missing or is not valid JSON
/// (the parser's message, with the byte position, is appended).
Json readJsonFile(const std::string& path);

}  // namespace til
