#pragma once
// The fixed cameras of reports/render.h, shared by the projection (ProjectToPixel) and the
// OpenGL renderer (render_gl.cc). Internal to reports/.
#include <algorithm>

#include <Eigen/Core>

#include "reports/render.h"

namespace grain::camera {

// Eye coordinates of a world point: (right, up, toward the camera).
inline Eigen::Vector3d Eye(const Eigen::Vector3d& p, View view) {
  return view == View::kFront ? Eigen::Vector3d(p.y(), p.z(), -p.x()) : Eigen::Vector3d(p.y(), p.x(), p.z());
}

// The eye-space window [u0, u1] x [v0, v1] framing the box at equal scale on both axes.
struct Window {
  double u0, u1, v0, v1, near, far;
};

inline Window Frame(View view, const RenderOptions& o) {
  const Eigen::Vector3d a = Eye(o.lower, view), b = Eye(o.upper, view);
  const Eigen::Vector3d lo = a.cwiseMin(b), hi = a.cwiseMax(b);
  const double scale = std::min(o.width / (hi.x() - lo.x()), o.height / (hi.y() - lo.y()));  // px per m
  const double uc = 0.5 * (lo.x() + hi.x()), vc = 0.5 * (lo.y() + hi.y());
  // glOrtho's near and far are distances along -z_eye.
  return {uc - 0.5 * o.width / scale,
          uc + 0.5 * o.width / scale,
          vc - 0.5 * o.height / scale,
          vc + 0.5 * o.height / scale,
          -hi.z() - 1.0,
          -lo.z() + 1.0};
}

}  // namespace grain::camera
