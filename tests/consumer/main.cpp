// Fits points scaled by 3 through the installed fit library and checks the answer.
#include <osteoscale/fit/fit.h>

#include <cmath>
#include <iostream>

int main() {
  Eigen::Matrix3Xd x(3, 4);
  x << 0, 1, 0, 0,  //
      0, 0, 1, 0,   //
      0, 0, 0, 1;
  const osteoscale::FitResult fit = osteoscale::fitSimilarity(x, 3.0 * x, Eigen::VectorXd::Ones(4));
  std::cout << "consumer: scale " << fit.transform.scale << "\n";
  return std::abs(fit.transform.scale - 3.0) < 1e-12 ? 0 : 1;
}
