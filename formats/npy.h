#pragma once
// NumPy .npy files: https://numpy.org/doc/stable/reference/generated/numpy.lib.format.html
#include <cstddef>
#include <string>
#include <vector>

#include "common/positions.h"

namespace grain {

struct NpyArray {
  std::vector<size_t> shape;  // as in the header; {} for a scalar
  std::vector<double> data;   // C order, converted to double
  std::string dtype;          // the file's descr: "<f4" or "<f8"
};

// Reads a float32 or float64, little-endian, C-order .npy file (format 1.0, 2.0 or 3.0).
// Throws UserError naming `path` for: a missing or unreadable file, a file that is not
// .npy, an unsupported dtype or byte order, Fortran order, or a truncated data block.
NpyArray ReadNpy(const std::string& path);

// Reads a point cloud: an .npy array of shape [N,3] with N >= 1 and finite coordinates.
// Throws UserError naming `path` and the problem otherwise.
Positionsd ReadPositions(const std::string& path);

// Reads point weights: an .npy array of shape [count] with finite, non-negative values that
// are not all zero. Throws UserError naming `path` and the problem otherwise.
Eigen::VectorXd ReadWeights(const std::string& path, size_t count);

// Writes `data` (C order, prod(shape) values) as a little-endian float64 .npy file.
// Writes to a temporary file beside `path` and renames it, so `path` is either the old
// file or the complete new one. Throws UserError when the file cannot be written.
void WriteNpy(const std::string& path, const double* data, const std::vector<size_t>& shape);
void WritePositions(const std::string& path, const Positionsd& positions);

}  // namespace grain
