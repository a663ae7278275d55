// euroc_to_bag DIR OUT.bag [--duration S]: EuRoC ASL folder -> rosbag with the official bag's topics and types.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "toa_imu_localization/ros/bag_writer.h"
#include "toa_imu_localization/ros/ground_truth_input.h"

int main(int argc, char** argv) {
  const char* usage = "Usage: euroc_to_bag DIR OUT.bag [--duration S]\n"
                      "  --duration S: only up to S seconds after the first ground-truth pose\n"
                      "  DIR: official EuRoC folder (mav0/...) or the flat layout of data/euroc_V1_01_easy\n"
                      "  Writes /imu0 (sensor_msgs/Imu) and /vicon/firefly_sbx/firefly_sbx (TransformStamped, the Vicon\n"
                      "  marker pose = body pose * T_BS of vicon0/sensor.yaml).\n";
  if (argc >= 2 && (std::string(argv[1]) == "-h" || std::string(argv[1]) == "--help")) return std::printf("%s", usage), 0;
  til::ros_layer::BagWriteOptions opt;
  opt.T_BS = til::ros_layer::eurocViconTBS();
  if (argc == 5 && std::string(argv[3]) == "--duration") opt.duration_s = std::atof(argv[4]);
  else if (argc != 3) return std::fprintf(stderr, "euroc_to_bag: expected DIR OUT.bag\n%s", usage), 2;
  try {
    const auto data = til::loadDataset(argv[1]);
    const auto st = til::ros_layer::writeEurocBag(data, argv[2], opt);
    std::printf("euroc_to_bag: wrote %s: %zu IMU, %zu ground-truth messages, %.1f s\n", argv[2], st.imu, st.groundtruth,
                st.t_end - st.t_begin);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "euroc_to_bag: %s\n", e.what());
    return 1;
  }
  return 0;
}
