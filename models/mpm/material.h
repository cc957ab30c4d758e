#pragma once
// Drucker-Prager sand with Hencky (log) strain: the elastic stress and the plastic return
// mapping of Klar et al. 2016 ("Drucker-Prager elastoplasticity for sand animation",
// Sec. 7), with the volume correction of Tampubolon et al. 2017.
#include <Eigen/Core>

#include "models/mpm/mpm_config.h"

namespace grain {

struct SandMaterial {
  explicit SandMaterial(const SandConfig& config);
  double mu;      // Pa, shear modulus
  double lambda;  // Pa, first Lame parameter
  double alpha;   // Drucker-Prager cone slope sqrt(2/3) 2 sin(phi) / (3 - sin(phi))
  double density;
  double WaveSpeed() const;  // m/s, elastic P-wave speed sqrt((lambda + 2 mu) / rho)
};

// F = U diag(sigma) V^T with U, V rotations and sigma > 0 for det F > 0.
void Svd3(const Eigen::Matrix3d& F, Eigen::Matrix3d* U, Eigen::Vector3d* sigma, Eigen::Matrix3d* V);

// The same, starting from a previous V (F changes little in a substep): a few Jacobi
// rotations diagonalise V^T F^T F V. Falls back to Svd3 when they do not converge.
// `V` holds the guess on entry and the result on exit.
void Svd3Warm(const Eigen::Matrix3d& F, Eigen::Matrix3d* U, Eigen::Vector3d* sigma, Eigen::Matrix3d* V);

// Kirchhoff stress tau = U (2 mu eps + lambda tr(eps) I) U^T, eps = log sigma.
Eigen::Matrix3d KirchhoffStress(const SandMaterial& material, const Eigen::Matrix3d& U, const Eigen::Vector3d& sigma);

// Projects the elastic deformation gradient onto the yield surface (cohesionless cone),
// in place. `log_volume_gain` (Tampubolon's volume correction) is added to the trace and
// accumulates the volume the projection removes. Returns the singular values and their
// rotations of the projected F, for the stress. `V` is the previous right singular vectors
// (a warm start for Svd3Warm) on entry, the current ones on exit.
void ProjectDruckerPrager(const SandMaterial& material, Eigen::Matrix3d* F, double* log_volume_gain, Eigen::Matrix3d* U,
                          Eigen::Vector3d* sigma, Eigen::Matrix3d* V);

// One particle's plasticity and stress after a substep: projects F as ProjectDruckerPrager
// and returns the Kirchhoff stress of the result. For a small strain from a rotation
// (entries of F F^T - I below 0.02) it works on the spatial strain tensor by series of
// log and exp, with no SVD (agrees with the SVD path to 1e-12); otherwise the SVD path.
Eigen::Matrix3d ProjectAndStress(const SandMaterial& material, Eigen::Matrix3d* F, double* log_volume_gain,
                                 Eigen::Matrix3d* V);

}  // namespace grain
