#include "models/mpm/material.h"

#include <cmath>
#include <utility>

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
  bool good =
      eigen.info() == Eigen::Success && squared.minCoeff() > 1e-8 * squared.maxCoeff() && squared.minCoeff() > 0;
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

void Svd3Warm(const Eigen::Matrix3d& F, Eigen::Matrix3d* U, Eigen::Vector3d* sigma, Eigen::Matrix3d* V) {
  Eigen::Matrix3d B = V->transpose() * (F.transpose() * F) * *V;
  Eigen::Matrix3d W = *V;
  const double scale = B.trace();
  bool converged = false;
  for (int sweep = 0; sweep < 4 && !converged; ++sweep) {
    for (const auto& [p, q] : {std::pair{0, 1}, std::pair{0, 2}, std::pair{1, 2}}) {
      const double off = B(p, q);
      if (std::abs(off) <= 1e-300) continue;
      // Jacobi rotation zeroing B(p, q) (Numerical Recipes, Sec. 11.1).
      const double theta = (B(q, q) - B(p, p)) / (2 * off);
      const double t = (theta >= 0 ? 1 : -1) / (std::abs(theta) + std::sqrt(theta * theta + 1));
      const double c = 1 / std::sqrt(t * t + 1), s = t * c;
      const int r = 3 - p - q;
      const double brp = B(r, p), brq = B(r, q);
      B(p, p) -= t * off;
      B(q, q) += t * off;
      B(p, q) = B(q, p) = 0;
      B(r, p) = B(p, r) = c * brp - s * brq;
      B(r, q) = B(q, r) = s * brp + c * brq;
      for (int k = 0; k < 3; ++k) {
        const double wp = W(k, p), wq = W(k, q);
        W(k, p) = c * wp - s * wq;
        W(k, q) = s * wp + c * wq;
      }
    }
    converged = std::abs(B(0, 1)) + std::abs(B(0, 2)) + std::abs(B(1, 2)) < 1e-15 * scale;
  }
  const Eigen::Vector3d squared = B.diagonal();
  if (converged && squared.minCoeff() > 1e-8 * squared.maxCoeff()) {
    *sigma = squared.cwiseSqrt();
    *U = F * W * sigma->cwiseInverse().asDiagonal();
    if ((U->transpose() * *U - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-9 && U->determinant() > 0) {
      *V = W;
      return;
    }
  }
  Svd3(F, U, sigma, V);
}

Eigen::Matrix3d KirchhoffStress(const SandMaterial& material, const Eigen::Matrix3d& U, const Eigen::Vector3d& sigma) {
  const Eigen::Vector3d eps = sigma.array().abs().log().matrix();
  const Eigen::Vector3d principal = 2 * material.mu * eps + Eigen::Vector3d::Constant(material.lambda * eps.sum());
  return U * principal.asDiagonal() * U.transpose();
}

void ProjectDruckerPrager(const SandMaterial& material, Eigen::Matrix3d* F, double* log_volume_gain, Eigen::Matrix3d* U,
                          Eigen::Vector3d* sigma, Eigen::Matrix3d* V_inout) {
  Eigen::Matrix3d& V = *V_inout;
  Svd3Warm(*F, U, sigma, &V);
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

namespace {

// Terms of a power series in a matrix whose entries are at most `size` that leave an
// error below 1e-14: the k-th term is bounded by (3 size)^k.
int SeriesTerms(double size) {
  const double norm = 3 * size;
  int terms = 1;
  for (double bound = norm; bound > 1e-14 && terms < 12; bound *= norm) ++terms;
  return terms;
}

// exp(M) for a symmetric M with small entries, by its series.
Eigen::Matrix3d SmallExp(const Eigen::Matrix3d& M) {
  const int terms = SeriesTerms(M.cwiseAbs().maxCoeff());
  Eigen::Matrix3d result = Eigen::Matrix3d::Identity() + M, term = M;
  for (int k = 2; k <= terms; ++k) {
    term = (term * M) / k;
    result += term;
  }
  return result;
}

}  // namespace

Eigen::Matrix3d ProjectAndStress(const SandMaterial& material, Eigen::Matrix3d* F, double* log_volume_gain,
                                 Eigen::Matrix3d* V) {
  const Eigen::Matrix3d X = *F * F->transpose() - Eigen::Matrix3d::Identity();
  if (X.cwiseAbs().maxCoeff() < 0.02) {
    // Small strain: the spatial Hencky strain eps = log(F F^T) / 2 = U diag(log sigma) U^T
    // by the series of log(I + X), to 1e-14. The return mapping
    // acts on eps's eigenvalues only through polynomials of eps, so it can be done on the
    // tensor: F = exp(eps) R, and the projected F is exp(eps_new - eps) F.
    Eigen::Matrix3d power = X, log_b = X;
    const int terms = SeriesTerms(X.cwiseAbs().maxCoeff());
    for (int k = 2; k <= terms; ++k) {
      power = power * X;
      log_b += ((k % 2 == 0) ? -1.0 : 1.0) / k * power;
    }
    const Eigen::Matrix3d eps = 0.5 * log_b;
    const double trace_elastic = eps.trace();
    const double trace = trace_elastic + *log_volume_gain;
    const Eigen::Matrix3d deviatoric = eps - trace_elastic / 3 * Eigen::Matrix3d::Identity();
    const double norm = deviatoric.norm();
    if (trace >= 0) {
      // Case II, the tip: no elastic strain left, F becomes its rotation exp(-eps) F.
      *log_volume_gain += trace_elastic;
      *F = SmallExp(-eps) * *F;
      return Eigen::Matrix3d::Zero();
    }
    const double delta_gamma =
        norm + (3 * material.lambda + 2 * material.mu) / (2 * material.mu) * trace * material.alpha;
    if (delta_gamma <= 0 || norm < 1e-15) {
      // Case I, elastic.
      return 2 * material.mu * eps + material.lambda * trace_elastic * Eigen::Matrix3d::Identity();
    }
    // Case III: back to the cone along the deviatoric direction; the trace is kept.
    const Eigen::Matrix3d step = -(delta_gamma / norm) * deviatoric;
    *F = SmallExp(step) * *F;
    const Eigen::Matrix3d projected = eps + step;
    return 2 * material.mu * projected + material.lambda * trace_elastic * Eigen::Matrix3d::Identity();
  }
  Eigen::Matrix3d U;
  Eigen::Vector3d sigma;
  ProjectDruckerPrager(material, F, log_volume_gain, &U, &sigma, V);
  return KirchhoffStress(material, U, sigma);
}

}  // namespace grain
