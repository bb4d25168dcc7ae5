// make_synthetic N OUT.csv [SEED]: N raw samples mx,my,mz under a fixed, known distortion (hard
// iron (412, -233, 1017) counts, full soft iron with axis ratio 1.8, field 1075 counts, 1 % noise),
// directions uniform on the sphere. Deterministic for a seed (std::mt19937_64 and a Box-Muller
// transform written here, so the numbers do not depend on the standard library's distributions).
#include <fmt/format.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

namespace {
double uniform01(std::mt19937_64& rng) {
  return (rng() >> 11) * (1.0 / 9007199254740992.0);
}
double normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - uniform01(rng), u2 = uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: make_synthetic N OUT.csv [SEED]\n");
    return 2;
  }
  const long n = std::atol(argv[1]);
  std::mt19937_64 rng(argc > 3 ? std::strtoull(argv[3], nullptr, 10) : 1);
  const Eigen::Vector3d b(412.0, -233.0, 1017.0);
  const Eigen::Matrix3d q =
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Eigen::Matrix3d w = q * Eigen::Vector3d(1.0, 1.8, 1.3).asDiagonal() * q.transpose();
  w /= std::cbrt(w.determinant());
  const Eigen::Matrix3d w_inv = w.inverse();
  const double field = 1075.0, sigma = 0.01 * field;
  std::FILE* f = std::fopen(argv[2], "w");
  if (!f) {
    std::perror(argv[2]);
    return 1;
  }
  std::fputs("mx,my,mz\n", f);
  for (long i = 0; i < n; ++i) {
    Eigen::Vector3d d(normal(rng), normal(rng), normal(rng));
    d.normalize();
    const Eigen::Vector3d x =
        b + w_inv * (field * d) + sigma * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
    fmt::print(f, "{:.2f},{:.2f},{:.2f}\n", x.x(), x.y(), x.z());
  }
  return std::fclose(f) == 0 ? 0 : 1;
}
