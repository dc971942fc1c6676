#include <pinocchio/multibody.hpp>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <chrono>
#include <iostream>
#include <algorithm>
#include <vector>
int main(int argc, char** argv) {
  pinocchio::Model model;
  // RABBIT, as in models/rabbit.urdf: five revolute-y joints in a chain.
  using namespace pinocchio;
  double z[5] = {0, 0.4, 0.4, 0, -0.4};
  double m[5] = {3.2, 6.8, 12.0, 6.8, 3.2};
  double c[5] = {0.16, 0.29, 0.24, -0.11, -0.24};
  double I[5] = {0.2, 0.47, 1.33, 0.47, 0.2};
  JointIndex parent = 0;
  for (int k = 0; k < 5; ++k) {
    SE3 place = SE3::Identity(); place.translation() << 0, 0, z[k];
    parent = model.addJoint(parent, JointModelRY(), place, "j" + std::to_string(k));
    Eigen::Matrix3d In = Eigen::Vector3d(I[k], I[k], 0.01 * I[k]).asDiagonal();
    model.appendBodyToJoint(parent, Inertia(m[k], Eigen::Vector3d(0, 0, c[k]), In), SE3::Identity());
  }
  (void)argc; (void)argv;
  model.gravity.linear() << 0, 0, -9.81;
  pinocchio::Data data(model);
  Eigen::VectorXd q(5), v(5), tau(5), a(5);
  q << 0.2, 0.3, -0.4, -0.3, 0.4; v << -0.8, 0.5, 0.4, 1.0, -1.5; tau << 0, 1, -2, 3, -4;
  Eigen::LLT<Eigen::MatrixXd> llt(5);
  std::vector<double> per;
  double sink = 0;
  for (int rep = 0; rep < 200; ++rep) {
    auto t0 = std::chrono::steady_clock::now();
    const int n = 20000;
    for (int i = 0; i < n; ++i) {
      q[0] = 0.2 + 1e-7 * i;
      pinocchio::crba(model, data, q);
      data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
      pinocchio::nonLinearEffects(model, data, q, v);
      llt.compute(data.M);
      a = llt.solve(tau - data.nle);
      sink += a[0];
    }
    auto t1 = std::chrono::steady_clock::now();
    per.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / n);
  }
  std::sort(per.begin(), per.end());
  std::cout << "pinocchio crba+nle+LLT: fastest " << per.front() << " ns, median " << per[per.size()/2] << " ns  (" << sink << ")\n";
}
