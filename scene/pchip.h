#pragma once
// Piecewise cubic Hermite interpolation (PCHIP) with Fritsch–Carlson slopes and scipy's
// end conditions (scipy.interpolate.PchipInterpolator): monotone between knots where the
// data are, no overshoot. The planner's via-points are interpolated this way (paper
// Sec. IV-C: Q = 6 via-points, "piecewise cubic hermite interpolating polynomial").
#include <vector>

#include <Eigen/Core>

namespace grain {

// Slopes at the knots. Requires: knots_x strictly increasing, sizes equal and >= 2.
std::vector<double> PchipSlopes(const std::vector<double>& knots_x, const std::vector<double>& knots_y);

// Values at `x` (each inside [knots_x.front(), knots_x.back()]; outside, the end cubic is
// extended, as scipy does). Requires as PchipSlopes.
std::vector<double> PchipInterpolate(const std::vector<double>& knots_x, const std::vector<double>& knots_y,
                                     const std::vector<double>& x);

// d values / d knots_y of PchipInterpolate: [x.size(), knots]. The slopes are differentiated
// where they are smooth (a harmonic mean, an end's three-point estimate, or 3 delta where
// that limit holds); a slope set to 0 by a sign change has derivative 0. Requires as
// PchipSlopes.
Eigen::MatrixXd PchipJacobian(const std::vector<double>& knots_x, const std::vector<double>& knots_y,
                              const std::vector<double>& x);

}  // namespace grain
