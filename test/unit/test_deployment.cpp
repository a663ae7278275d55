// The deployment file loader (common/deployment.h): the default file is the paper's five stations, optional keys
// are parsed, "first K" keeps the file order, and every error names the file, the line and the entry.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>

#include "toa_imu_localization/common/deployment.h"
#include "helpers/stations.h"

using namespace til;

namespace {

std::string writeFile(const std::string& name, const std::string& text) {
  const std::string path = std::string(TIL_BINARY_DIR) + "/" + name;
  std::ofstream(path) << text;
  return path;
}

// The message of the ConfigError thrown by loadDeployment(path) ("" if it loads).
std::string errorOf(const std::string& path) {
  try {
    loadDeployment(path);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

bool mentions(const std::string& msg, const std::string& part) { return msg.find(part) != std::string::npos; }

const char* kHeader = "base_stations:\n";
const char* kGood1 = "  - {id: 1, position_m: [0.0, 0.0, 1.0], prs_id: 1, comb_offset: 0}\n";

}  // namespace

TEST(Deployment, DefaultFileIsThePapersFiveStations) {
  const auto s = loadDeployment(til::testing::defaultDeploymentFile());
  // The paper's BS1..BS5 in the Vicon frame (PAPER_FACTS.md item 2), PRS ids 1..5, comb offsets 0..4.
  const Vec3 paper[5] = {{-10, -7, 2}, {7, 13, 3}, {25, -35, 4}, {-6, 9, 5}, {-4, -14, 6}};
  ASSERT_EQ(s.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(s[i].bs.id, i + 1);
    EXPECT_EQ((s[i].bs.p_in_world - paper[i]).norm(), 0.0) << "BS" << i + 1;  // exact: decimal literals in the file
    EXPECT_EQ(s[i].prs_id, i + 1);
    EXPECT_EQ(s[i].comb_offset, i);
    EXPECT_FALSE(s[i].position_sigma_m.has_value());
    EXPECT_FALSE(s[i].clock_offset_ns.has_value());
  }
}

// The file loader is the stream loader on the opened file: the same stations from text in memory, and the errors
// name what the caller called the text.
TEST(Deployment, FromAStreamAsFromTheFile) {
  const std::string path = til::testing::defaultDeploymentFile();
  std::ifstream f(path);
  std::istringstream in(std::string(std::istreambuf_iterator<char>(f), {}));
  const auto a = loadDeployment(path), b = loadDeployment(in, "memory");
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].bs.id, b[i].bs.id);
    EXPECT_EQ(a[i].bs.p_in_world, b[i].bs.p_in_world);
  }
  std::istringstream bad(std::string(kHeader) + "  - {id: 1, position_m: [0.0, 0.0]}\n");
  std::string msg;
  try {
    loadDeployment(bad, "the message");
  } catch (const ConfigError& e) {
    msg = e.what();
  }
  EXPECT_TRUE(mentions(msg, "the message")) << msg;
  std::istringstream broken("base_stations: [\n");
  try {
    loadDeployment(broken, "the message");
    ADD_FAILURE() << "invalid YAML accepted";
  } catch (const ConfigError& e) {
    EXPECT_TRUE(mentions(e.what(), "the message:")) << e.what();
  }
}

TEST(Deployment, OptionalKeysAreStored) {
  const auto p = writeFile("dep_optional.yaml", std::string(kHeader) + kGood1 +
                                                    "  - id: 7\n    position_m: [1, 2, 3]\n    prs_id: 9\n"
                                                    "    comb_offset: 2\n    position_sigma_m: 0.05\n"
                                                    "    clock_offset_ns: -3.5\n    range_bias_m: -0.25\n");
  const auto s = loadDeployment(p);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_FALSE(s[0].position_sigma_m.has_value());
  EXPECT_EQ(s[1].bs.id, 7);
  EXPECT_EQ(s[1].bs.p_in_world, Vec3(1, 2, 3));
  ASSERT_TRUE(s[1].position_sigma_m.has_value());
  EXPECT_DOUBLE_EQ(*s[1].position_sigma_m, 0.05);
  ASSERT_TRUE(s[1].clock_offset_ns.has_value());
  EXPECT_DOUBLE_EQ(*s[1].clock_offset_ns, -3.5);
  EXPECT_FALSE(s[0].range_bias_m.has_value());
  ASSERT_TRUE(s[1].range_bias_m.has_value());
  EXPECT_DOUBLE_EQ(*s[1].range_bias_m, -0.25);
}

TEST(Deployment, FirstKKeepsTheFileOrder) {
  const auto p = writeFile("dep_order.yaml", std::string(kHeader) +
                                                 "  - {id: 9, position_m: [0, 0, 1], prs_id: 1, comb_offset: 0}\n"
                                                 "  - {id: 2, position_m: [1, 0, 1], prs_id: 2, comb_offset: 1}\n"
                                                 "  - {id: 5, position_m: [2, 0, 1], prs_id: 3, comb_offset: 2}\n");
  const auto two = loadStations(p, 2);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0].bs.id, 9);
  EXPECT_EQ(two[1].bs.id, 2);
  EXPECT_EQ(loadStations(p, 0).size(), 3u);  // 0: all
  EXPECT_EQ(positionsOf(two)[1].p_in_world, Vec3(1, 0, 1));
  try {
    loadStations(p, 4);
    FAIL() << "K = 4 of 3 accepted";
  } catch (const ConfigError& e) {
    EXPECT_TRUE(mentions(e.what(), "--num-bs 4 is not in 1..3")) << e.what();
    EXPECT_TRUE(mentions(e.what(), p)) << e.what();
  }
  EXPECT_THROW(firstStations(two, -1, "x"), ConfigError);
}

// Each bad entry: the message names the file with the entry's line, and the entry by place and id.
TEST(Deployment, EachErrorNamesTheFileAndTheEntry) {
  struct Case {
    const char* name;
    std::string entry;  // the second entry of the file (line 3); the first one is valid
    std::string expected;
  };
  const std::vector<Case> cases = {
      {"duplicate_id", "  - {id: 1, position_m: [1, 0, 1], prs_id: 2, comb_offset: 1}\n", "duplicate bs id 1"},
      {"missing_field", "  - {id: 2, position_m: [1, 0, 1], prs_id: 2}\n", "missing key 'comb_offset'"},
      {"unknown_key", "  - {id: 2, position_m: [1, 0, 1], prs_id: 2, comb_offset: 1, posiiton_sigma_m: 1}\n",
       "unknown key 'posiiton_sigma_m'"},
      {"nan_position", "  - {id: 2, position_m: [1, .nan, 1], prs_id: 2, comb_offset: 1}\n", "position is not finite"},
      {"inf_position", "  - {id: 2, position_m: [1, 0, .inf], prs_id: 2, comb_offset: 1}\n", "position is not finite"},
      {"short_position", "  - {id: 2, position_m: [1, 0], prs_id: 2, comb_offset: 1}\n", "must have 3 numbers"},
      {"text_position", "  - {id: 2, position_m: [1, a, 0], prs_id: 2, comb_offset: 1}\n",
       "list item is not a number: 'a'"},
      {"zero_sigma", "  - {id: 2, position_m: [1, 0, 1], prs_id: 2, comb_offset: 1, position_sigma_m: 0}\n",
       "position_sigma_m = 0.000000: must be positive"},
      {"negative_sigma", "  - {id: 2, position_m: [1, 0, 1], prs_id: 2, comb_offset: 1, position_sigma_m: -1}\n",
       "must be positive and finite"},
      {"prs_id_range", "  - {id: 2, position_m: [1, 0, 1], prs_id: 4096, comb_offset: 1}\n",
       "prs_id = 4096: must be in 0..4095"},
      {"comb_offset_range", "  - {id: 2, position_m: [1, 0, 1], prs_id: 2, comb_offset: 12}\n",
       "comb_offset = 12: must be in 0..11"},
      {"same_prs_identity", "  - {id: 2, position_m: [1, 0, 1], prs_id: 1, comb_offset: 0}\n", "not be separable"},
      {"fractional_id", "  - {id: 2.5, position_m: [1, 0, 1], prs_id: 2, comb_offset: 1}\n", "not an integer"},
      {"zero_id", "  - {id: 0, position_m: [1, 0, 1], prs_id: 2, comb_offset: 1}\n", "id = 0: must be >= 1"},
      {"nonfinite_clock", "  - {id: 2, position_m: [1, 0, 1], prs_id: 2, comb_offset: 1, clock_offset_ns: .nan}\n",
       "clock_offset_ns is not finite"},
      {"nonfinite_bias", "  - {id: 2, position_m: [1, 0, 1], prs_id: 2, comb_offset: 1, range_bias_m: .inf}\n",
       "range_bias_m is not finite"},
  };
  for (const auto& c : cases) {
    const std::string path = writeFile(std::string("dep_") + c.name + ".yaml", std::string(kHeader) + kGood1 + c.entry);
    const std::string e = errorOf(path);
    ASSERT_FALSE(e.empty()) << c.name << " was accepted";
    // One problem, one line: the header line plus exactly one problem line.
    EXPECT_EQ(std::count(e.begin(), e.end(), '\n'), 1) << c.name << ":\n" << e;
    EXPECT_TRUE(mentions(e, c.expected)) << c.name << ":\n" << e;
    EXPECT_TRUE(mentions(e, path + ":3: base station #2")) << c.name << ": file, line or entry not named:\n" << e;
  }
}

TEST(Deployment, EveryProblemOfAnEntryIsListed) {
  const auto p = writeFile("dep_many.yaml", std::string(kHeader) + kGood1 +
                                                "  - {id: 2, position_m: [1, 0], prs_id: x, comb_offset: 1, foo: 1}\n");
  const std::string e = errorOf(p);
  for (const char* part : {"must have 3 numbers", "key 'prs_id': not a number: 'x'", "unknown key 'foo'"})
    EXPECT_TRUE(mentions(e, part)) << part << " not in:\n" << e;
}

TEST(Deployment, BadFilesAreErrorsNamingTheFile) {
  const std::string missing = std::string(TIL_BINARY_DIR) + "/no_such_deployment.yaml";
  EXPECT_TRUE(mentions(errorOf(missing), "cannot read config file '" + missing + "'"));
  const auto syntax = writeFile("dep_syntax.yaml", std::string(kHeader) + "  - {id: 1, position_m: [0, 0, 1\n");
  EXPECT_TRUE(mentions(errorOf(syntax), syntax + ":")) << errorOf(syntax);
  EXPECT_TRUE(mentions(errorOf(syntax), "not valid YAML")) << errorOf(syntax);
  const auto empty_list = writeFile("dep_empty.yaml", "base_stations: []\n");
  EXPECT_TRUE(mentions(errorOf(empty_list), "expected a non-empty list")) << errorOf(empty_list);
  const auto no_key = writeFile("dep_nokey.yaml", "stations:\n" + std::string(kGood1));
  EXPECT_TRUE(mentions(errorOf(no_key), "missing key 'base_stations'")) << errorOf(no_key);
  EXPECT_TRUE(mentions(errorOf(no_key), "unknown key 'stations'")) << errorOf(no_key);
  // The old flat format (bsN_position_m keys) is rejected with a pointer to what is expected.
  const auto old = writeFile("dep_old.yaml", "num_base_stations: 1\nbs1_position_m: [0, 0, 1]\n");
  EXPECT_TRUE(mentions(errorOf(old), "missing key 'base_stations'")) << errorOf(old);
  EXPECT_TRUE(mentions(errorOf(old), old + ":1: unknown key 'num_base_stations'")) << errorOf(old);
  const auto not_map = writeFile("dep_entry_scalar.yaml", std::string(kHeader) + kGood1 + "  - 5\n");
  EXPECT_TRUE(mentions(errorOf(not_map), not_map + ":3: base station #2: expected a mapping")) << errorOf(not_map);
}

// The value checks live in one function, shared with the radio layer (radio::validateBaseStations).
TEST(Deployment, StationProblemsUseTheGivenNamesAndCombSize) {
  auto s = til::testing::paperStations();
  EXPECT_TRUE(stationProblems(s, 6, [](size_t) { return std::string(); }).empty());
  s[2].comb_offset = 6;
  const auto p = stationProblems(s, 6, [](size_t i) { return "entry " + std::to_string(i) + ": "; });
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0], "entry 2: comb_offset = 6: must be in 0..5");
}
