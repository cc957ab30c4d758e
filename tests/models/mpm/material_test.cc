#include "models/mpm/material.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <gtest/gtest.h>

namespace grain {
namespace {

Eigen::Matrix3d Rotation(std::mt19937_64& generator) {
  std::normal_distribution<double> normal;
  Eigen::Matrix3d m;
  for (int i = 0; i < 9; ++i) m(i / 3, i % 3) = normal(generator);
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) r.col(0) = -r.col(0);
  return r;
}

TEST(MaterialTest, BothSvdsReconstructFWithRotations) {
  std::mt19937_64 generator(1);
  std::uniform_real_distribution<double> stretch(0.7, 1.3);
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector3d s(stretch(generator), stretch(generator), trial % 7 == 0 ? 1.0 : stretch(generator));
    const Eigen::Matrix3d F = Rotation(generator) * s.asDiagonal() * Rotation(generator).transpose();
    Eigen::Matrix3d U, V;
    Eigen::Vector3d sigma;
    Svd3(F, &U, &sigma, &V);
    EXPECT_LT((U * sigma.asDiagonal() * V.transpose() - F).norm(), 1e-12);
    EXPECT_NEAR(U.determinant(), 1, 1e-12);
    EXPECT_NEAR(V.determinant(), 1, 1e-12);
    // Warm start from a nearby V, as in a substep.
    Eigen::Matrix3d guess = V * Eigen::AngleAxisd(0.01, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    Svd3Warm(F, &U, &sigma, &guess);
    EXPECT_LT((U * sigma.asDiagonal() * guess.transpose() - F).norm(), 1e-12);
    EXPECT_NEAR(U.determinant(), 1, 1e-12);
  }
}

TEST(MaterialTest, StressIsTheDerivativeOfTheHenckyEnergy) {
  // tau = (d psi / d F) F^T with psi = mu |log sigma|^2 + lambda/2 (tr log sigma)^2.
  const SandMaterial material(SandConfig{});
  const auto energy = [&](const Eigen::Matrix3d& F) {
    const Eigen::Vector3d eps = Eigen::JacobiSVD<Eigen::Matrix3d>(F).singularValues().array().log();
    return material.mu * eps.squaredNorm() + 0.5 * material.lambda * eps.sum() * eps.sum();
  };
  Eigen::Matrix3d F;
  F << 1.02, 0.01, -0.003, 0.004, 0.97, 0.02, -0.01, 0.005, 1.01;
  Eigen::Matrix3d U, V;
  Eigen::Vector3d sigma;
  Svd3(F, &U, &sigma, &V);
  Eigen::Matrix3d P;  // d psi / d F by central differences
  const double h = 1e-7;
  for (int i = 0; i < 9; ++i) {
    Eigen::Matrix3d plus = F, minus = F;
    plus(i / 3, i % 3) += h;
    minus(i / 3, i % 3) -= h;
    P(i / 3, i % 3) = (energy(plus) - energy(minus)) / (2 * h);
  }
  const Eigen::Matrix3d tau = KirchhoffStress(material, U, sigma);
  EXPECT_LT((P * F.transpose() - tau).norm(), 1e-4 * tau.norm());
}

TEST(MaterialTest, ReturnMappingEndsOnOrInsideTheConeAndExpansionAtTheTip) {
  const SandMaterial material(SandConfig{});
  std::mt19937_64 generator(2);
  std::uniform_real_distribution<double> stretch(0.9, 1.05);
  for (int trial = 0; trial < 300; ++trial) {
    Eigen::Matrix3d F = Rotation(generator) *
                        Eigen::Vector3d(stretch(generator), stretch(generator), stretch(generator)).asDiagonal() *
                        Rotation(generator).transpose();
    double gain = 0;
    Eigen::Matrix3d U, V = Eigen::Matrix3d::Identity();
    Eigen::Vector3d sigma;
    const double volume_before = std::log(F.determinant());
    ProjectDruckerPrager(material, &F, &gain, &U, &sigma, &V);
    const Eigen::Vector3d eps = sigma.array().log();
    const double trace = eps.sum();
    const Eigen::Vector3d deviatoric = eps - Eigen::Vector3d::Constant(trace / 3);
    if (volume_before >= 0) {
      EXPECT_LT(eps.norm(), 1e-12);  // expansion: stress free
    } else {
      // Yield function of Klar et al.: |dev| + (3 lambda + 2 mu)/(2 mu) tr alpha <= 0.
      EXPECT_LE(
          deviatoric.norm() + (3 * material.lambda + 2 * material.mu) / (2 * material.mu) * trace * material.alpha,
          1e-12);
    }
    // The volume the projection took away is what the correction holds.
    EXPECT_NEAR(gain, volume_before - std::log(F.determinant()), 1e-12);
  }
}

TEST(MaterialTest, TheSmallStrainPathGivesTheSvdPathsStressAndProjection) {
  const SandMaterial material(SandConfig{});
  std::mt19937_64 generator(3);
  std::normal_distribution<double> strain(0.0, 0.003);
  int elastic = 0;
  int paths[3] = {0, 0, 0};  // tip, elastic, cone
  for (int trial = 0; trial < 2000; ++trial) {
    Eigen::Matrix3d E;
    for (int i = 0; i < 9; ++i) E(i / 3, i % 3) = strain(generator);
    // Compressed, sheared or expanded by turns.
    E = 0.5 * (E + E.transpose()) + (trial % 3 == 0 ? 0.004 : -0.004) * Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d F0 = Rotation(generator) * (Eigen::Matrix3d::Identity() + E);
    Eigen::Matrix3d F_fast = F0, F_svd = F0, V_fast = Eigen::Matrix3d::Identity(), V_svd = V_fast;
    double gain_fast = 0, gain_svd = 0;
    const Eigen::Matrix3d tau_fast = ProjectAndStress(material, &F_fast, &gain_fast, &V_fast);
    Eigen::Matrix3d U;
    Eigen::Vector3d sigma;
    ProjectDruckerPrager(material, &F_svd, &gain_svd, &U, &sigma, &V_svd);
    const Eigen::Matrix3d tau_svd = KirchhoffStress(material, U, sigma);
    EXPECT_LT((tau_fast - tau_svd).norm(), 1e-9 * std::max(1.0, tau_svd.norm()));
    EXPECT_LT((F_fast - F_svd).norm(), 1e-12);
    ++paths[gain_svd > 0 ? 0 : (F_svd == F0 ? 1 : 2)];
    EXPECT_NEAR(gain_fast, gain_svd, 1e-14);
    elastic += F_fast == F0;
  }
  // Every case of the return mapping was exercised.
  EXPECT_GT(paths[0], 50);
  EXPECT_GT(paths[1], 50);
  EXPECT_GT(paths[2], 50);
  EXPECT_EQ(elastic, paths[1]);
}

}  // namespace
}  // namespace grain
