// The layers of the code. The core libraries (every folder of src/ but ros, nodes, nodelets) never include ROS
// headers: they serve the offline tools, tests and benchmarks without a ROS installation in the loop. And no folder
// includes or links a folder that is not below it in the order of kBelow (the ROS layer, in particular, never
// reaches the experiment code).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <regex>
#include <set>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kCoreDirs = {"common", "io",    "sim",   "backend",   "radio",
                                            "estimation", "input", "eval", "experiment"};

// Matches an #include of a ROS header: ros/, rosbag/, tf2*/, *_msgs/, XmlRpc, message_filters, pluginlib.
const std::regex kRosInclude(
    R"(^\s*#\s*include\s*[<"]\s*(ros/|rosbag/|tf2[a-z_]*/|[a-z_]*_msgs/|XmlRpc|message_filters/|pluginlib/|toa_imu_localization/ros/|toa_imu_localization/Toa))");

// Calls f(folder, "file:line: text", text) for every line of every file in the folder dirs of include/ and src/.
template <typename F>
void forEachLine(const fs::path& root, const std::vector<std::string>& dirs, F f) {
  for (const auto& sub : {fs::path("include/toa_imu_localization"), fs::path("src")}) {
    for (const auto& dir : dirs) {
      const fs::path d = root / sub / dir;
      if (!fs::exists(d)) continue;
      for (const auto& e : fs::recursive_directory_iterator(d)) {
        if (!e.is_regular_file()) continue;
        std::ifstream in(e.path());
        std::string line;
        int n = 0;
        while (std::getline(in, line)) f(dir, e.path().string() + ":" + std::to_string(++n) + ": " + line, line);
      }
    }
  }
}

std::vector<std::string> offendingLines(const fs::path& root) {
  std::vector<std::string> bad;
  forEachLine(root, kCoreDirs, [&](const std::string&, const std::string& where, const std::string& line) {
    if (std::regex_search(line, kRosInclude)) bad.push_back(where);
  });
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

// The folders each folder may include directly (and, through them, everything below those): one job per folder.
const std::map<std::string, std::vector<std::string>> kBelow = {
    {"common", {}},                                 // types, SO(3), parameter tables, deployments, input checks
    {"io", {"common"}},                             // dataset readers and writers per format, JSON
    {"sim", {"io"}},                                // synthetic flights, injected faults
    {"backend", {"common"}},                        // factors and the incremental smoother
    {"radio", {"common"}},                          // the 5G signal and geometry layer
    {"estimation", {"backend", "io"}},              // the estimators, their interface and factory, integrity
    {"input", {"estimation"}},                      // streams into an estimator: sequencing, ground truth
    {"eval", {"input"}},                            // metrics of a run against ground truth, reports
    {"experiment", {"eval", "sim", "radio"}},       // offline runs, sweeps, consistency, calibration
    {"ros", {"eval", "sim", "radio"}},              // the ROS layer: never the experiments
    {"nodes", {"ros"}},
    {"nodelets", {"ros"}}};

// Every folder reachable from f through kBelow (f excluded).
std::set<std::string> below(const std::string& f) {
  std::set<std::string> out;
  std::vector<std::string> todo = kBelow.at(f);
  while (!todo.empty()) {
    const std::string g = todo.back();
    todo.pop_back();
    if (!out.insert(g).second) continue;
    for (const auto& h : kBelow.at(g)) todo.push_back(h);
  }
  return out;
}

const std::regex kProjectInclude(R"(^\s*#\s*include\s*[<"]toa_imu_localization/([a-z_]+)/)");

// "file:line: text" for every include of a project folder that is not the including file's own nor below it.
std::vector<std::string> upwardIncludes(const fs::path& root) {
  std::vector<std::string> bad, dirs;
  for (const auto& kv : kBelow) dirs.push_back(kv.first);
  forEachLine(root, dirs, [&](const std::string& dir, const std::string& where, const std::string& line) {
    std::smatch m;
    if (!std::regex_search(line, m, kProjectInclude)) return;
    const std::string g = m[1].str();
    if (g != dir && !below(dir).count(g)) bad.push_back(where);
  });
  return bad;
}

// The folders of src/ and include/: each must have its place in kBelow (a new folder is placed deliberately).
std::vector<std::string> unplacedFolders(const fs::path& root) {
  std::vector<std::string> out;
  for (const auto& sub : {fs::path("include/toa_imu_localization"), fs::path("src")})
    for (const auto& e : fs::directory_iterator(root / sub))
      if (e.is_directory() && !kBelow.count(e.path().filename().string())) out.push_back(e.path().string());
  return out;
}

}  // namespace

TEST(LayerOrder, NoFolderIncludesAFolderAboveIt) {
  const auto bad = upwardIncludes(TIL_SOURCE_DIR);
  std::string all;
  for (const auto& b : bad) all += b + "\n";
  EXPECT_TRUE(bad.empty()) << "includes against the layer order (kBelow in this file):\n" << all;
}

TEST(LayerOrder, EveryFolderHasItsPlace) {
  const auto extra = unplacedFolders(TIL_SOURCE_DIR);
  std::string all;
  for (const auto& f : extra) all += f + "\n";
  EXPECT_TRUE(extra.empty()) << "folders without a place in kBelow:\n" << all;
}

TEST(LayerOrder, TheRosLayerNeverReachesTheExperiments) {
  EXPECT_EQ(below("ros").count("experiment"), 0u);
  EXPECT_EQ(below("nodes").count("experiment"), 0u);
  for (const auto& kv : kBelow) EXPECT_EQ(below(kv.first).count(kv.first), 0u) << kv.first << " is below itself";
}

// The libraries link as the folders include: each til_core_library(til_X X LIBS ...) of CMakeLists.txt names only
// project libraries of folders below X, and the ROS layer's list (TIL_ROS_CORE_LIBS) holds no experiment library.
TEST(LayerOrder, LibrariesLinkOnlyDownwards) {
  std::ifstream in(std::string(TIL_SOURCE_DIR) + "/CMakeLists.txt");
  ASSERT_TRUE(in.good());
  const std::string cm((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::regex lib(R"(til_core_library\((til_[a-z_]+)\s+([a-z_]+)\s+LIBS([^)]*)\))");
  const std::regex dep(R"(\btil_([a-z_]+)\b)");
  size_t libs = 0;
  for (auto it = std::sregex_iterator(cm.begin(), cm.end(), lib); it != std::sregex_iterator(); ++it) {
    ++libs;
    const std::string folder = (*it)[2].str();
    ASSERT_TRUE(kBelow.count(folder)) << folder;
    const auto ok = below(folder);
    const std::string deps = (*it)[3].str();
    for (auto d = std::sregex_iterator(deps.begin(), deps.end(), dep); d != std::sregex_iterator(); ++d)
      EXPECT_TRUE(ok.count((*d)[1].str())) << (*it)[1].str() << " links til_" << (*d)[1].str();
  }
  EXPECT_EQ(libs, 9u);  // one per core folder (kCoreDirs)
  std::smatch m;
  ASSERT_TRUE(std::regex_search(cm, m, std::regex(R"(set\(TIL_ROS_CORE_LIBS([^)]*)\))")));
  EXPECT_EQ(m[1].str().find("til_experiment"), std::string::npos);
}

TEST(LayerOrder, DetectorCatchesAnUpwardInclude) {
  std::smatch m;
  const std::string up = "#include \"toa_imu_localization/experiment/offline_run.h\"";
  ASSERT_TRUE(std::regex_search(up, m, kProjectInclude));
  EXPECT_EQ(m[1].str(), "experiment");
  EXPECT_EQ(below("ros").count(m[1].str()), 0u);  // so the ROS layer including it is reported
  EXPECT_EQ(below("estimation").count("input"), 0u);
  const std::string other = "#include <Eigen/Core>";
  EXPECT_FALSE(std::regex_search(other, m, kProjectInclude));
  EXPECT_EQ(below("radio").count("eval"), 0u);  // independent: one including the other is reported
  EXPECT_EQ(below("eval").count("radio"), 0u);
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
