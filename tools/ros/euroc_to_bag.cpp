// euroc_to_bag DIR OUT.bag [--duration S] [--fault SPEC]: EuRoC ASL folder -> rosbag with the official bag's topics
// and types, optionally with IMU / ground-truth faults injected.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "toa_imu_localization/sim/faults.h"
#include "toa_imu_localization/ros/bag_writer.h"
#include "toa_imu_localization/ros/ground_truth_input.h"

int main(int argc, char** argv) {
  const char* usage = "Usage: euroc_to_bag DIR OUT.bag [--duration S] [--fault SPEC]\n"
                      "  --duration S: only up to S seconds after the first ground-truth pose\n"
                      "  --fault SPEC: IMU gaps, ground-truth gaps and IMU disorder of the fault spec (docs/faults.md;\n"
                      "    as offline_run --fault applies them, before the cut); range faults go to the generator\n"
                      "    node's faults parameter\n"
                      "  DIR: official EuRoC folder (mav0/...) or the flat layout of data/euroc_V1_01_easy\n"
                      "  Writes /imu0 (sensor_msgs/Imu) and /vicon/firefly_sbx/firefly_sbx (TransformStamped, the Vicon\n"
                      "  marker pose = body pose * T_BS of vicon0/sensor.yaml).\n";
  if (argc >= 2 && (std::string(argv[1]) == "-h" || std::string(argv[1]) == "--help")) return std::printf("%s", usage), 0;
  til::ros_layer::BagWriteOptions opt;
  opt.T_BS = til::ros_layer::eurocViconTBS();
  if (argc < 3 || argc % 2 == 0) return std::fprintf(stderr, "euroc_to_bag: expected DIR OUT.bag\n%s", usage), 2;
  til::pipeline::FaultSpec faults;
  for (int i = 3; i + 1 < argc; i += 2) {
    const std::string f = argv[i];
    if (f == "--duration") {
      char* end = nullptr;
      opt.duration_s = std::strtod(argv[i + 1], &end);
      if (end == argv[i + 1] || *end) return std::fprintf(stderr, "euroc_to_bag: --duration needs a number\n"), 2;
    } else if (f == "--fault") {
      try {
        faults = til::pipeline::FaultSpec::parse(argv[i + 1]);
      } catch (const std::exception& e) {
        return std::fprintf(stderr, "euroc_to_bag: --fault: %s\n", e.what()), 2;
      }
    } else {
      return std::fprintf(stderr, "euroc_to_bag: unknown option '%s'\n%s", f.c_str(), usage), 2;
    }
  }
  try {
    auto data = til::loadDataset(argv[1]);
    if (!faults.empty()) {
      if (data.groundtruth.empty()) throw std::runtime_error("the dataset has no ground truth");
      const auto c = til::pipeline::applyToDataset(faults, data.groundtruth.front().t_s, &data);
      std::printf("euroc_to_bag: faults %s: %zu IMU removed, %zu IMU pairs swapped, %zu ground-truth poses removed\n",
                  faults.str().c_str(), c.imu_removed, c.imu_swapped, c.gt_removed);
    }
    const auto st = til::ros_layer::writeEurocBag(data, argv[2], opt);
    std::printf("euroc_to_bag: wrote %s: %zu IMU, %zu ground-truth messages, %.1f s\n", argv[2], st.imu, st.groundtruth,
                st.t_end - st.t_begin);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "euroc_to_bag: %s\n", e.what());
    return 1;
  }
  return 0;
}
