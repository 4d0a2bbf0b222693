// Fits points scaled by 3 through the installed library and checks the answer.
#include <osteoscale/fit.h>
#include <osteoscale/report.h>

#include <cmath>
#include <iostream>

int main() {
  Eigen::Matrix3Xd x(3, 4);
  x << 0, 1, 0, 0,  //
      0, 0, 1, 0,   //
      0, 0, 0, 1;
  const osteoscale::FitResult fit = osteoscale::fitSimilarity(x, 3.0 * x, Eigen::VectorXd::Ones(4));
  const double scale = osteoscale::fitToJson(fit).at("scale").get<double>();
  std::cout << "consumer: scale " << scale << "\n";
  return std::abs(scale - 3.0) < 1e-12 ? 0 : 1;
}
