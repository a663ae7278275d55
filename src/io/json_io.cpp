/// @file json_io.cpp
/// @brief JSON file reading and writing with errors that name the file.
#include "toa_imu_localization/io/json_io.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "toa_imu_localization/io/dataset_io.h"

namespace til {

std::string jsonText(const Json& j) { return j.dump(2) + "\n"; }

void writeJsonFile(const std::string& path, const Json& j) {
  const std::filesystem::path p(path);
  std::error_code ec;
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path(), ec);
  std::ofstream f(path, std::ios::trunc);
  if (!f) throw DatasetError("cannot write " + path);
  f << jsonText(j);
  f.flush();
  if (!f) throw DatasetError("failed writing " + path);
}

Json readJsonFile(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw DatasetError("cannot read " + path);
  std::stringstream ss;
  ss << f.rdbuf();
  try {
    return Json::parse(ss.str());
  } catch (const nlohmann::json::exception& e) {
    throw DatasetError(path + ": not valid JSON: " + e.what());
  }
}

}  // namespace til
