// rostest node for pf_node (test/ros/test_baseline_pf.test); the body is shared with the other baseline node.
#include "ros/baseline_interface.h"

TEST(BaselineInterface, PfOdometryTfStatus) { baseline_interface::run("pf"); }

int main(int argc, char** argv) { return baseline_interface::main(argc, argv, "test_pf_node_interface"); }
