// rostest node for estimator_node's runtime reconfiguration: calls ~set_parameters (the service behind
// rqt_reconfigure and dynparam) with bad and good values. A set with a bad value is refused as a whole: the answer
// and the parameter server keep the values in force. A good set is answered and stored as sent.
#include <dynamic_reconfigure/Reconfigure.h>
#include <gtest/gtest.h>
#include <ros/ros.h>

#include <limits>
#include <string>

namespace {

const char* kService = "/estimator_node/set_parameters";

struct Set {
  std::vector<std::pair<std::string, double>> doubles;
  std::vector<std::pair<std::string, std::string>> strs;
};

dynamic_reconfigure::Config call(const Set& s) {
  dynamic_reconfigure::Reconfigure srv;
  for (const auto& d : s.doubles) {
    dynamic_reconfigure::DoubleParameter p;
    p.name = d.first;
    p.value = d.second;
    srv.request.config.doubles.push_back(p);
  }
  for (const auto& d : s.strs) {
    dynamic_reconfigure::StrParameter p;
    p.name = d.first;
    p.value = d.second;
    srv.request.config.strs.push_back(p);
  }
  EXPECT_TRUE(ros::service::call(kService, srv));
  return srv.response.config;
}

double num(const dynamic_reconfigure::Config& c, const std::string& name) {
  for (const auto& d : c.doubles)
    if (d.name == name) return d.value;
  ADD_FAILURE() << name << " missing from the answer";
  return std::numeric_limits<double>::quiet_NaN();
}
std::string str(const dynamic_reconfigure::Config& c, const std::string& name) {
  for (const auto& d : c.strs)
    if (d.name == name) return d.value;
  ADD_FAILURE() << name << " missing from the answer";
  return "";
}
double param(const std::string& name) {
  double v = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(ros::param::get("/estimator_node/" + name, v)) << name;
  return v;
}

}  // namespace

TEST(Reconfigure, RefusesBadSetsAndTakesGoodOnes) {
  ASSERT_TRUE(ros::service::waitForService(kService, ros::Duration(30.0))) << kService << " never appeared";
  // The node's own parameters (config/estimator.yaml) are in force at the start.
  auto c = call({});
  EXPECT_EQ(str(c, "range_robust_kernel"), "huber");
  EXPECT_DOUBLE_EQ(num(c, "range_robust_threshold"), 3.0);
  EXPECT_DOUBLE_EQ(num(c, "range_gate_sigmas"), 6.0);
  EXPECT_DOUBLE_EQ(num(c, "relinearize_threshold"), 0.1);
  EXPECT_DOUBLE_EQ(num(c, "path_rate_hz"), 2.0);

  c = call({{{"range_gate_sigmas", -1.0}}, {}});
  EXPECT_DOUBLE_EQ(num(c, "range_gate_sigmas"), 6.0);
  EXPECT_DOUBLE_EQ(param("range_gate_sigmas"), 6.0);
  c = call({{}, {{"range_robust_kernel", "tukey"}}});
  EXPECT_EQ(str(c, "range_robust_kernel"), "huber");
  c = call({{{"path_rate_hz", 0.0}}, {}});
  EXPECT_DOUBLE_EQ(num(c, "path_rate_hz"), 2.0);
  // One bad value refuses the whole set: the good relinearize_threshold beside it is not taken either.
  c = call({{{"range_robust_threshold", -2.0}, {"relinearize_threshold", 0.2}}, {}});
  EXPECT_DOUBLE_EQ(num(c, "range_robust_threshold"), 3.0);
  EXPECT_DOUBLE_EQ(num(c, "relinearize_threshold"), 0.1);
  EXPECT_DOUBLE_EQ(param("relinearize_threshold"), 0.1);

  c = call({{{"range_gate_sigmas", 4.0}, {"relinearize_threshold", 0.2}, {"path_rate_hz", 5.0}},
            {{"range_robust_kernel", "cauchy"}}});
  EXPECT_DOUBLE_EQ(num(c, "range_gate_sigmas"), 4.0);
  EXPECT_DOUBLE_EQ(num(c, "relinearize_threshold"), 0.2);
  EXPECT_DOUBLE_EQ(num(c, "path_rate_hz"), 5.0);
  EXPECT_EQ(str(c, "range_robust_kernel"), "cauchy");
  EXPECT_DOUBLE_EQ(param("range_gate_sigmas"), 4.0);
  // A refusal now keeps the new values in force, not the startup ones.
  c = call({{{"range_gate_sigmas", std::numeric_limits<double>::quiet_NaN()}}, {}});
  EXPECT_DOUBLE_EQ(num(c, "range_gate_sigmas"), 4.0);
  // The max-mixture is selectable too (its mixture parameters are the node's startup ones, valid).
  c = call({{}, {{"range_robust_kernel", "max_mixture"}}});
  EXPECT_EQ(str(c, "range_robust_kernel"), "max_mixture");
  EXPECT_DOUBLE_EQ(num(c, "range_gate_sigmas"), 4.0);
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_reconfigure");
  ros::NodeHandle nh;
  return RUN_ALL_TESTS();
}
