// rostest node for eskf_node (test/ros/test_baseline_eskf.test); the body is shared with the other baseline node.
#include "ros/baseline_interface.h"

TEST(BaselineInterface, EskfOdometryTfStatus) { baseline_interface::run("eskf"); }

int main(int argc, char** argv) { return baseline_interface::main(argc, argv, "test_eskf_node_interface"); }
