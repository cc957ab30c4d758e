#include "models/mpm/material.h"

#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

namespace grain {

SandMaterial::SandMaterial(const SandConfig& config) {
  const double E = config.youngs_modulus, nu = config.poisson_ratio;
  mu = E / (2 * (1 + nu));
  lambda = E * nu / ((1 + nu) * (1 - 2 * nu));
  const double s = std::sin(config.friction_angle * M_PI / 180);
  alpha = std::sqrt(2.0 / 3.0) * 2 * s / (3 - s);
  density = config.density;
}

double SandMaterial::WaveSpeed() const { return std::sqrt((lambda + 2 * mu) / density); }

void Svd3(const Eigen::Matrix3d& F, Eigen::Matrix3d* U, Eigen::Vector3d* sigma, Eigen::Matrix3d* V) {
  // F^T F = V sigma^2 V^T in closed form, then U = F V / sigma: fast, and accurate while
  // F is well conditioned (sand's F stays near a rotation). Otherwise, Jacobi SVD.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen;
  eigen.computeDirect(F.transpose() * F);
  const Eigen::Vector3d squared = eigen.eigenvalues();
  bool good = eigen.info() == Eigen::Success && squared.minCoeff() > 1e-8 * squared.maxCoeff() &&
              squared.minCoeff() > 0;
  if (good) {
    *V = eigen.eigenvectors();
    if (V->determinant() < 0) V->col(0) = -V->col(0);
    *sigma = squared.cwiseSqrt();
    *U = F * *V * sigma->cwiseInverse().asDiagonal();
    // Orthonormality lost to near-equal singular values shows here.
    good = (U->transpose() * *U - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-9;
  }
  if (!good) {
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
    *U = svd.matrixU();
    *V = svd.matrixV();
    *sigma = svd.singularValues();
    // Make U and V rotations; a reflection goes into the smallest singular value's sign.
    if (U->determinant() < 0) {
      U->col(2) = -U->col(2);
      (*sigma)(2) = -(*sigma)(2);
    }
    if (V->determinant() < 0) {
      V->col(2) = -V->col(2);
      (*sigma)(2) = -(*sigma)(2);
    }
  }
}

Eigen::Matrix3d KirchhoffStress(const SandMaterial& material, const Eigen::Matrix3d& U,
                                const Eigen::Vector3d& sigma) {
  const Eigen::Vector3d eps = sigma.array().abs().log().matrix();
  const Eigen::Vector3d principal = 2 * material.mu * eps + Eigen::Vector3d::Constant(material.lambda * eps.sum());
  return U * principal.asDiagonal() * U.transpose();
}

void ProjectDruckerPrager(const SandMaterial& material, Eigen::Matrix3d* F, double* log_volume_gain,
                          Eigen::Matrix3d* U, Eigen::Vector3d* sigma) {
  Eigen::Matrix3d V;
  Svd3(*F, U, sigma, &V);
  const Eigen::Vector3d eps = sigma->array().abs().max(1e-12).log().matrix();
  const double trace = eps.sum() + *log_volume_gain;
  const Eigen::Vector3d deviatoric = eps - Eigen::Vector3d::Constant(eps.sum() / 3);
  const double norm = deviatoric.norm();
  Eigen::Vector3d projected = eps;
  if (trace >= 0 || norm < 1e-15) {
    // Case II: expansion (or a pure volume change with no shear): the cone's tip.
    if (trace >= 0) projected.setZero();
  } else {
    const double delta_gamma =
        norm + (3 * material.lambda + 2 * material.mu) / (2 * material.mu) * trace * material.alpha;
    // Case I: inside the cone, elastic. Case III: return along the deviatoric direction.
    if (delta_gamma > 0) projected = eps - delta_gamma / norm * deviatoric;
  }
  if (projected != eps) {
    *log_volume_gain += eps.sum() - projected.sum();
    *sigma = projected.array().exp().matrix();
    *F = *U * sigma->asDiagonal() * V.transpose();
  }
}

}  // namespace grain
