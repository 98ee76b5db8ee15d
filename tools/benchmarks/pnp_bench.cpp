// tools/bench pnp: our PnP solvers against OpenCV's on the same data.
// 1. The synthetic protocol of the EPnP paper and the PnP toolbox.
// 2. The thermography field protocol: the thesis camera, nine laser points on one
//    field of the 4 m cylinder at 550 mm, mapping error on the part surface.
#include <Eigen/Core>
#include <chrono>
#include <functional>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <random>

#include "reconstruction/camera/pnp.hpp"
#include "tests/support/synthetic.hpp"
#include "tools/benchmarks/bench_output.hpp"

namespace thermocell::bench {
namespace {

struct Trial {
  Rigid3d truth;
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
};

struct Estimate {
  bool ok = false;
  Rigid3d pose;
};

using Solver = std::function<Estimate(const CameraIntrinsics&, const Trial&)>;

std::vector<PnpCorrespondence> correspondences(const Trial& t) {
  std::vector<PnpCorrespondence> out;
  for (std::size_t i = 0; i < t.points.size(); ++i) out.push_back({static_cast<int>(i), t.points[i], t.pixels[i]});
  return out;
}

// `sigma_px`: the spot noise the caller states, as the spot detector reports it.
Solver ours(PnpMethod method, bool refine, double sigma_px) {
  return [=](const CameraIntrinsics& camera, const Trial& t) {
    PnpOptions options;
    options.method = method;
    options.refine = refine;
    options.pixel_sigma_px = sigma_px;
    options.reject_outlier = false;  // the protocol has no outliers; compare like with like
    const PnpResult r = solve_pnp(camera, correspondences(t), options);
    return Estimate{r.ok, r.cam_from_part};
  };
}

Solver opencv(int flag) {
  return [=](const CameraIntrinsics& camera, const Trial& t) {
    std::vector<cv::Point3d> object;
    std::vector<cv::Point2d> image;
    for (std::size_t i = 0; i < t.points.size(); ++i) {
      object.emplace_back(t.points[i].x(), t.points[i].y(), t.points[i].z());
      image.emplace_back(t.pixels[i].x(), t.pixels[i].y());
    }
    const cv::Matx33d k(camera.fx, camera.skew, camera.cx, 0, camera.fy, camera.cy, 0, 0, 1);
    const std::vector<double> dist = {camera.k1, camera.k2, camera.p1, camera.p2, camera.k3};
    cv::Mat rvec, tvec;
    bool ok = false;
    try {
      ok = cv::solvePnP(object, image, k, dist, rvec, tvec, false, flag);
    } catch (const cv::Exception&) {
      ok = false;
    }
    if (!ok) return Estimate{};
    cv::Mat r;
    cv::Rodrigues(rvec, r);
    Eigen::Matrix3d re;
    Eigen::Vector3d te;
    cv::cv2eigen(r, re);
    cv::cv2eigen(tvec, te);
    if (!re.allFinite() || !te.allFinite()) return Estimate{};
    return Estimate{true, Rigid3d(re, te)};
  };
}

// Rotation error of the PnP literature: the largest angle between corresponding
// columns of the two rotation matrices, in degrees.
double rotation_error_deg(const Rigid3d& a, const Rigid3d& b) {
  const Eigen::Matrix3d ra = a.rotation_matrix(), rb = b.rotation_matrix();
  double worst = 0;
  for (int c = 0; c < 3; ++c) worst = std::max(worst, std::acos(std::clamp(ra.col(c).dot(rb.col(c)), -1.0, 1.0)));
  return worst * 180 / M_PI;
}

struct Method {
  std::string name;
  Solver solve;
  bool planar_only = false;
};

std::vector<Method> methods(double sigma_px) {
  return {{"ours_auto", ours(PnpMethod::Auto, true, sigma_px)},
          {"ours_dlt_lm", ours(PnpMethod::Dlt, true, sigma_px)},
          {"ours_epnp", ours(PnpMethod::Epnp, false, sigma_px)},
          {"ours_epnp_lm", ours(PnpMethod::Epnp, true, sigma_px)},
          {"ours_lhm", ours(PnpMethod::Lhm, false, sigma_px)},
          {"ours_ppnp", ours(PnpMethod::Ppnp, false, sigma_px)},
          {"opencv_epnp", opencv(cv::SOLVEPNP_EPNP)},
          {"opencv_sqpnp", opencv(cv::SOLVEPNP_SQPNP)},
          {"opencv_iterative", opencv(cv::SOLVEPNP_ITERATIVE)},
          {"opencv_ippe", opencv(cv::SOLVEPNP_IPPE), true}};
}

enum class PointSet { Ordinary, QuasiSingular, Planar };

Trial synthetic_trial(const CameraIntrinsics& camera, PointSet set, int n, double sigma, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-2, 2), quasi(1, 2), depth(4, 8), half(-0.5, 0.5);
  std::normal_distribution<double> noise(0, sigma);
  Trial t;
  const Eigen::Matrix3d r = test::random_rotation(rng);
  if (set == PointSet::Planar) {
    const Eigen::Vector3d translation(half(rng), half(rng), depth(rng));
    t.truth = Rigid3d(r, translation);
    for (int i = 0; i < n; ++i) t.points.emplace_back(u(rng), u(rng), 0);
  } else {
    std::vector<Eigen::Vector3d> in_cam;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int i = 0; i < n; ++i) {
      const bool q = set == PointSet::QuasiSingular;
      in_cam.emplace_back(q ? quasi(rng) : u(rng), q ? quasi(rng) : u(rng), depth(rng));
      mean += in_cam.back();
    }
    mean /= n;
    // World points centred on the cloud, as in the PnP toolbox.
    t.truth = Rigid3d(r, mean);
    for (const auto& p : in_cam) t.points.push_back(t.truth.inverse() * p);
  }
  for (const auto& p : t.points) {
    t.pixels.push_back(project(camera, t.truth * p) + Eigen::Vector2d(noise(rng), noise(rng)));
  }
  return t;
}

void synthetic_protocol(int trials) {
  const CameraIntrinsics camera = test::epnp_protocol_camera();
  for (const auto& [set, set_name] : {std::pair{PointSet::Ordinary, "ordinary"}, std::pair{PointSet::QuasiSingular, "quasi-singular"},
                                      std::pair{PointSet::Planar, "planar"}}) {
    for (int n : {6, 10, 20}) {
      for (double sigma : {0.5, 1.0, 2.0, 5.0}) {
        const std::vector<Method> all = methods(sigma);
        std::mt19937_64 rng(1000 + n * 10 + static_cast<int>(sigma * 10));
        std::vector<Trial> data;
        for (int i = 0; i < trials; ++i) data.push_back(synthetic_trial(camera, set, n, sigma, rng));
        const std::string case_name = std::string(set_name) + " n=" + std::to_string(n) + " sigma=" + 
                                      nlohmann::json(sigma).dump();
        std::map<std::string, double> mean_rotation, us_per_solve;
        for (const Method& m : all) {
          if (m.planar_only && set != PointSet::Planar) continue;
          std::vector<double> rotation, translation;
          int failed = 0;
          int above_5deg = 0;
          const auto start = std::chrono::steady_clock::now();
          std::vector<Estimate> estimates;
          for (const Trial& t : data) estimates.push_back(m.solve(camera, t));
          const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count() / trials;
          for (std::size_t i = 0; i < data.size(); ++i) {
            if (!estimates[i].ok) {
              ++failed;
              continue;
            }
            const double e = rotation_error_deg(estimates[i].pose, data[i].truth);
            rotation.push_back(e);
            if (e > 5) ++above_5deg;
            translation.push_back(100 * (estimates[i].pose.translation() - data[i].truth.translation()).norm() /
                                  data[i].truth.translation().norm());
          }
          const std::string c = case_name + " " + m.name;
          emit("pnp", c, "rot_err_deg_mean", mean(rotation), "deg");
          emit("pnp", c, "rot_err_deg_median", percentile(rotation, 50), "deg");
          emit("pnp", c, "trans_err_pct_mean", mean(translation), "%");
          emit("pnp", c, "trials_above_5deg", above_5deg + failed, "trials");
          emit("pnp", c, "us_per_solve", us, "us");
          mean_rotation[m.name] = mean(rotation);
          us_per_solve[m.name] = us;
        }
        double best_opencv = INFINITY;
        std::string best_name;
        for (const auto& [name, value] : mean_rotation) {
          if (name.rfind("opencv_", 0) == 0 && value < best_opencv) {
            best_opencv = value;
            best_name = name;
          }
        }
        emit("pnp", case_name + " ours_auto vs " + best_name, "ratio_rot_err_mean_auto_vs_best_opencv",
             mean_rotation["ours_auto"] / best_opencv, "ratio");
        emit("pnp", case_name, "ratio_us_auto_vs_opencv_sqpnp", us_per_solve["ours_auto"] / us_per_solve["opencv_sqpnp"],
             "ratio");
      }
    }
  }
}

// Where the ray through `pixel` under `cam_from_part` meets the 4 m cylinder.
std::optional<Eigen::Vector3d> hit_cylinder(const CameraIntrinsics& camera, const Rigid3d& cam_from_part,
                                            const Eigen::Vector2d& pixel) {
  const auto ray = undistort_pixel(camera, pixel);
  if (!ray) return std::nullopt;
  const Rigid3d part_from_cam = cam_from_part.inverse();
  const Eigen::Vector3d o = part_from_cam.translation() - Eigen::Vector3d(0, 0, -2000);
  const Eigen::Vector3d d = part_from_cam.rotation() * Eigen::Vector3d(ray->x(), ray->y(), 1);
  // |(o + s d) projected on xz| = R
  const double a = d.x() * d.x() + d.z() * d.z();
  const double b = 2 * (o.x() * d.x() + o.z() * d.z());
  const double c = o.x() * o.x() + o.z() * o.z() - 2000.0 * 2000.0;
  const double disc = b * b - 4 * a * c;
  if (disc < 0) return std::nullopt;
  const double s = (-b - std::sqrt(disc)) / (2 * a);
  if (s <= 0) return std::nullopt;
  return part_from_cam.translation() + s * d;
}

void field_protocol(int trials) {
  const CameraIntrinsics camera = test::thesis_camera();
  for (double sigma : {0.1, 0.3, 1.0}) {
    const std::vector<Method> all = methods(sigma);
    std::mt19937_64 rng(77 + static_cast<int>(sigma * 10));
    std::uniform_real_distribution<double> s_pos(-400, 400), y_pos(-170, 170);
    std::normal_distribution<double> noise(0, sigma);
    struct Field {
      Trial trial;
      std::vector<Eigen::Vector3d> probes;
    };
    std::vector<Field> fields;
    for (int i = 0; i < trials; ++i) {
      const double s = s_pos(rng), y = y_pos(rng);
      Field f;
      f.trial.truth = test::field_camera(s, y, 2.0, rng);
      f.trial.points = test::field_points(s, y);
      for (const auto& p : f.trial.points) {
        f.trial.pixels.push_back(project(camera, f.trial.truth * p) + Eigen::Vector2d(noise(rng), noise(rng)));
      }
      // Probes over the whole footprint (194 x 155 mm at 550 mm), not only at the points.
      for (double ds = -90; ds <= 90; ds += 30) {
        for (double dy = -70; dy <= 70; dy += 35) f.probes.push_back(test::cylinder_point(s + ds, y + dy));
      }
      fields.push_back(f);
    }
    const std::string case_name = "field sigma=" + nlohmann::json(sigma).dump();
    std::map<std::string, std::pair<double, double>> surface;  // mean, p95
    std::map<std::string, double> us_per_solve;
    for (const Method& m : all) {
      std::vector<double> per_field_max;
      int failed = 0;
      const auto start = std::chrono::steady_clock::now();
      std::vector<Estimate> estimates;
      for (const Field& f : fields) estimates.push_back(m.solve(camera, f.trial));
      const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count() / trials;
      for (std::size_t i = 0; i < fields.size(); ++i) {
        if (!estimates[i].ok) {
          ++failed;
          continue;
        }
        double worst = 0;
        for (const auto& p : fields[i].probes) {
          const Eigen::Vector2d pixel = project(camera, fields[i].trial.truth * p);
          const auto hit = hit_cylinder(camera, estimates[i].pose, pixel);
          worst = std::max(worst, hit ? (*hit - p).norm() : INFINITY);
        }
        per_field_max.push_back(worst);
      }
      const std::string c = case_name + " " + m.name;
      emit("pnp", c, "surface_err_mm_mean", mean(per_field_max), "mm");
      emit("pnp", c, "surface_err_mm_p95", percentile(per_field_max, 95), "mm");
      emit("pnp", c, "failed_fields", failed, "fields");
      emit("pnp", c, "us_per_solve", us, "us");
      us_per_solve[m.name] = us;
      surface[m.name] = {mean(per_field_max), percentile(per_field_max, 95)};
    }
    double best_mean = INFINITY, best_p95 = INFINITY;
    for (const auto& [name, v] : surface) {
      if (name.rfind("opencv_", 0) != 0) continue;
      best_mean = std::min(best_mean, v.first);
      best_p95 = std::min(best_p95, v.second);
    }
    emit("pnp", case_name, "ratio_surface_err_mean_auto_vs_best_opencv", surface["ours_auto"].first / best_mean, "ratio");
    emit("pnp", case_name, "ratio_surface_err_p95_auto_vs_best_opencv", surface["ours_auto"].second / best_p95, "ratio");
    emit("pnp", case_name, "ratio_us_auto_vs_opencv_sqpnp", us_per_solve["ours_auto"] / us_per_solve["opencv_sqpnp"],
         "ratio");
  }
}

}  // namespace

int run_pnp_bench(int trials) {
  synthetic_protocol(trials);
  field_protocol(trials);
  return 0;
}

}  // namespace thermocell::bench
