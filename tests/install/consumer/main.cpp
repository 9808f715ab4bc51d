// An outside program using the installed library.
#include <hyplan/core/se3.hpp>

#include <cstdio>

int main() {
  using namespace hyplan;
  const Vec3 w(0.1, -0.2, 0.3);
  const double err = (so3_log(so3_exp(w)) - w).norm();
  std::printf("so3 round trip error %.3e\n", err);
  return err < 1e-12 ? 0 : 1;
}
