#pragma once
// Particle positions, one particle a row (docs/architecture.md, "Core types").
#include <Eigen/Core>

namespace grain {

template <class T>
using Positions = Eigen::Matrix<T, Eigen::Dynamic, 3, Eigen::RowMajor>;  // [N,3] m
using Positionsd = Positions<double>;
using Positionsf = Positions<float>;

}  // namespace grain
