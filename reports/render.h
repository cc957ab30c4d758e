#pragma once
// Off-screen rendering of particle distributions (issue 6; paper Fig. 4, 6): OSMesa, no
// display or GPU. Particles are shaded spheres (point-sprite impostors that write depth),
// the container's edges are lines. Two fixed views per scene, so that images of different
// runs line up:
//   front: looking along +X at the Y-Z plane (where the pouring happens): right = +y, up = +z;
//   top:   looking down -Z: right = +y, up = +x.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/positions.h"
#include "formats/dataset.h"

namespace grain {

enum class View { kFront, kTop };

struct RenderOptions {
  int width = 800;
  int height = 600;
  double radius = 0.0025;                    // m, sphere radius of a particle
  Eigen::Vector3d lower{-0.05, -0.05, 0.0};  // m, the world box the camera frames
  Eigen::Vector3d upper{0.15, 0.30, 0.35};
  Eigen::Vector3d container{0.1, 0.2, 0.2};  // m, the container's size (edges drawn); zero: none
};

struct Cloud {
  const Positionsd* points;
  std::array<float, 3> color;  // RGB in [0, 1]
};

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // row-major from the top row, 3 bytes per pixel
  std::array<uint8_t, 3> At(int column, int row) const {
    const size_t i = 3 * (static_cast<size_t>(row) * width + column);
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

// The pixel (column, row from the top, fractional) where a world point lands in `view`.
Eigen::Vector2d ProjectToPixel(const Eigen::Vector3d& point, View view, const RenderOptions& options);

// Renders the clouds (later ones over earlier ones where they overlap in depth as spheres
// do) on a white background. Throws UserError when OSMesa cannot make a context.
Image Render(const std::vector<Cloud>& clouds, View view, const RenderOptions& options);

// Writes a PNG (OpenCV). Throws UserError (and removes the file) when it cannot be written
// or does not read back at its size.
void WritePng(const std::string& path, const Image& image);

// The colours of the figures: sand, cup, the target, a prediction (paper Fig. 4, 6).
constexpr std::array<float, 3> kSandColor{0.85f, 0.65f, 0.30f};
constexpr std::array<float, 3> kCupColor{0.45f, 0.55f, 0.70f};
constexpr std::array<float, 3> kTargetColor{0.20f, 0.45f, 0.85f};
constexpr std::array<float, 3> kPredictedColor{0.90f, 0.35f, 0.15f};

// The prediction and the target in one image, each in its colour.
Image RenderOverlay(const Positionsd& predicted, const Positionsd& target, View view, const RenderOptions& options);
// `left` and `right` next to each other (same height), a grey line between.
Image SideBySide(const Image& left, const Image& right);

// One frame of a trajectory (sand and cup particles in their colours).
Image RenderFrame(const Trajectory& trajectory, int frame, View view, const RenderOptions& options);
// An MP4 video (OpenCV VideoWriter, mp4v) of every `stride`-th frame at `fps`. Throws
// UserError (and removes the file) when it cannot be written or does not read back with
// every one of those frames.
void WriteVideo(const std::string& path, const Trajectory& trajectory, View view, const RenderOptions& options,
                double fps = 25, int stride = 4);

}  // namespace grain
