// The core libraries (common, backend, radio, baseline, eval, pipeline) must never include ROS headers: they serve
// the offline tools, tests and benchmarks without a ROS installation in the loop. And no folder includes a folder
// above it: common < backend < radio, eval < baseline < pipeline < ros.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kCoreDirs = {"common", "backend", "radio", "baseline", "eval", "pipeline"};

// Matches an #include of a ROS header: ros/, rosbag/, tf2*/, *_msgs/, XmlRpc, message_filters, pluginlib.
const std::regex kRosInclude(
    R"(^\s*#\s*include\s*[<"]\s*(ros/|rosbag/|tf2[a-z_]*/|[a-z_]*_msgs/|XmlRpc|message_filters/|pluginlib/|toa_imu_localization/ros/|toa_imu_localization/Toa))");

std::vector<std::string> offendingLines(const fs::path& root) {
  std::vector<std::string> bad;
  for (const auto& sub : {fs::path("include/toa_imu_localization"), fs::path("src")}) {
    for (const auto& dir : kCoreDirs) {
      const fs::path d = root / sub / dir;
      if (!fs::exists(d)) continue;
      for (const auto& e : fs::recursive_directory_iterator(d)) {
        if (!e.is_regular_file()) continue;
        std::ifstream in(e.path());
        std::string line;
        int n = 0;
        while (std::getline(in, line)) {
          ++n;
          if (std::regex_search(line, kRosInclude)) bad.push_back(e.path().string() + ":" + std::to_string(n) + ": " + line);
        }
      }
    }
  }
  return bad;
}

}  // namespace

TEST(NoRosInCore, CoreSourcesIncludeNoRosHeader) {
  const auto bad = offendingLines(TIL_SOURCE_DIR);
  std::string all;
  for (const auto& b : bad) all += b + "\n";
  EXPECT_TRUE(bad.empty()) << "ROS includes in the core:\n" << all;
}

namespace {

// Level of each folder; a file may include folders of a lower level, and its own.
const std::map<std::string, int> kLevel = {{"common", 0}, {"backend", 1}, {"radio", 2}, {"eval", 2},
                                           {"baseline", 3}, {"pipeline", 4}, {"ros", 5}, {"nodes", 6}};
const std::regex kProjectInclude(R"(^\s*#\s*include\s*[<"]toa_imu_localization/([a-z_]+)/)");

// "file:line: text" for every include of a folder at the same or a higher level than the including file's (radio
// and eval share a level and are independent).
std::vector<std::string> upwardIncludes(const fs::path& root) {
  std::vector<std::string> bad;
  for (const auto& sub : {fs::path("include/toa_imu_localization"), fs::path("src")}) {
    for (const auto& kv : kLevel) {
      const fs::path d = root / sub / kv.first;
      if (!fs::exists(d)) continue;
      for (const auto& e : fs::recursive_directory_iterator(d)) {
        if (!e.is_regular_file()) continue;
        std::ifstream in(e.path());
        std::string line;
        int n = 0;
        while (std::getline(in, line)) {
          ++n;
          std::smatch m;
          if (!std::regex_search(line, m, kProjectInclude)) continue;
          const auto it = kLevel.find(m[1].str());
          if (it == kLevel.end() || it->first == kv.first) continue;
          if (it->second >= kv.second) bad.push_back(e.path().string() + ":" + std::to_string(n) + ": " + line);
        }
      }
    }
  }
  return bad;
}

}  // namespace

TEST(LayerOrder, NoFolderIncludesAFolderAboveIt) {
  const auto bad = upwardIncludes(TIL_SOURCE_DIR);
  std::string all;
  for (const auto& b : bad) all += b + "\n";
  EXPECT_TRUE(bad.empty()) << "includes against the folder order common < backend < radio, eval < baseline < "
                              "pipeline < ros:\n" << all;
}

TEST(LayerOrder, DetectorCatchesAnUpwardInclude) {
  std::smatch m;
  const std::string up = "#include \"toa_imu_localization/pipeline/estimator.h\"";
  ASSERT_TRUE(std::regex_search(up, m, kProjectInclude));
  EXPECT_EQ(m[1].str(), "pipeline");
  EXPECT_GT(kLevel.at("pipeline"), kLevel.at("baseline"));  // so baseline including it is reported
  const std::string other = "#include <Eigen/Core>";
  EXPECT_FALSE(std::regex_search(other, m, kProjectInclude));
  EXPECT_EQ(kLevel.at("radio"), kLevel.at("eval"));  // independent: one including the other is reported too
}

TEST(NoRosInCore, DetectorCatchesARosInclude) {
  // The check above is only worth something if the pattern fires on real ROS includes.
  for (const char* line : {"#include <ros/ros.h>", "#include <sensor_msgs/Imu.h>", "# include \"tf2_ros/buffer.h\"",
                           "#include <rosbag/bag.h>", "#include <toa_imu_localization/ToaRange.h>"}) {
    EXPECT_TRUE(std::regex_search(std::string(line), kRosInclude)) << line;
  }
  for (const char* line : {"#include <Eigen/Core>", "#include \"toa_imu_localization/backend/factor.h\"",
                           "#include <mrpt/poses/CPose3D.h>"}) {
    EXPECT_FALSE(std::regex_search(std::string(line), kRosInclude)) << line;
  }
}
