// evaluate: compare an estimated trajectory with ground truth (ATE, per-axis RMSE, rotation errors, RPE) and print
// the metrics as JSON (optionally also written to a file). Inputs may be TUM or EuRoC ASL files (detected by
// content); the ground truth may also be a dataset folder (any layout loadDataset() understands).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "toa_imu_localization/io/dataset_io.h"
#include "toa_imu_localization/eval/report.h"

namespace {

const char* kUsage =
    "Usage: evaluate --gt FILE --est FILE [--align] [--assoc nearest|interpolate] [--max-dt S] [--out FILE.json]\n"
    "                [--csv FILE.csv]\n"
    "Print trajectory error metrics as JSON (keys: ate_m, rmse_xyz_m, mean_m, median_m, max_m, rot_rmse_deg,\n"
    "rot_rmse_roll_pitch_deg, rot_rmse_yaw_deg, rpe_consecutive, rpe_1s, count, aligned). Files are TUM\n"
    "(t[s] x y z qx qy qz qw) or EuRoC ASL (t[ns],x,y,z,qw,qx,qy,qz,...), detected by content.\n"
    "  --gt FILE|DIR   ground truth (a dataset folder works too)\n"
    "  --est FILE      estimate\n"
    "  --align         Umeyama SE(3) alignment (no scale) before ATE and rotation errors (default: unaligned)\n"
    "  --assoc M       nearest (default) or interpolate (linear position, slerp rotation)\n"
    "  --max-dt S      largest time difference of an associated pair [s] (default 0.02)\n"
    "  --out FILE      also write the JSON to FILE\n"
    "  --csv FILE      write the per-pose errors of the associated pairs (after --align if given):\n"
    "                  t_s,err_x_m,err_y_m,err_z_m,err_m,rot_err_deg\n";

[[noreturn]] void usageError(const std::string& msg) {
  std::fprintf(stderr, "evaluate: %s\n%s", msg.c_str(), kUsage);
  std::exit(2);
}

struct Args {
  std::string gt_path, est_path, out_path, csv_path;
  til::eval::EvaluationOptions opt;
};

Args parse(int argc, char** argv) {
  Args r;
  til::eval::EvaluationOptions& opt = r.opt;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) usageError(a + " needs a value");
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (a == "--gt") {
      r.gt_path = value();
    } else if (a == "--est") {
      r.est_path = value();
    } else if (a == "--out") {
      r.out_path = value();
    } else if (a == "--csv") {
      r.csv_path = value();
    } else if (a == "--align") {
      opt.align = true;
    } else if (a == "--assoc") {
      const std::string m = value();
      if (m == "nearest") opt.association.method = til::eval::Association::kNearest;
      else if (m == "interpolate") opt.association.method = til::eval::Association::kInterpolate;
      else usageError("--assoc must be nearest or interpolate, got '" + m + "'");
    } else if (a == "--max-dt") {
      const std::string v = value();
      char* end = nullptr;
      opt.association.max_dt_s = std::strtod(v.c_str(), &end);
      if (v.empty() || *end != '\0' || !(opt.association.max_dt_s >= 0.0) || !std::isfinite(opt.association.max_dt_s))
        usageError("--max-dt expects a non-negative number of seconds, got '" + v + "'");
    } else {
      usageError("unknown option '" + a + "'");
    }
  }
  if (r.gt_path.empty() || r.est_path.empty()) usageError("--gt and --est are required");
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = parse(argc, argv);
  const std::string &gt_path = args.gt_path, &est_path = args.est_path, &out_path = args.out_path,
                    &csv_path = args.csv_path;
  const til::eval::EvaluationOptions& opt = args.opt;
  til::Trajectory gt, est;
  try {
    gt = til::loadGroundTruth(gt_path);
    est = til::readTrajectory(est_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "evaluate: %s\n", e.what());
    return 1;
  }
  try {
    const til::eval::EvaluationReport report = til::eval::evaluateTrajectory(est, gt, opt);
    if (report.unmatched > 0)
      std::fprintf(stderr,
                   "evaluate: warning: %zu of %zu poses of %s have no ground truth within %g s in %s (gaps or "
                   "non-overlapping ends); they are left out of every metric\n",
                   report.unmatched, report.est_poses, est_path.c_str(), opt.association.max_dt_s, gt_path.c_str());
    if (!csv_path.empty()) til::eval::writeErrorCsv(csv_path, est, gt, opt, report);
    const std::string json = til::eval::toJson(report);
    std::fputs(json.c_str(), stdout);
    if (!out_path.empty()) {
      std::ofstream out(out_path, std::ios::trunc);  // into an existing folder only
      out << json;
      out.flush();
      if (!out) throw std::runtime_error("cannot write the output file " + out_path);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "evaluate: %s (estimate: %s, ground truth: %s)\n", e.what(), est_path.c_str(),
                 gt_path.c_str());
    return 1;
  }
  return 0;
}
