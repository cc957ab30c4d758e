#include "reports/render.h"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>

#include "common/error.h"
#include "reports/camera.h"
#include "reports/render_plugin.h"

namespace grain {

const RenderPluginApi& RenderPlugin() {
  static const RenderPluginApi* api = nullptr;
  static std::string failure;
  static std::once_flag once;
  std::call_once(once, [] {
    std::vector<std::string> candidates;
    if (const char* env = std::getenv("GRAIN_RENDER_PLUGIN")) candidates.emplace_back(env);
    candidates.emplace_back(GRAIN_RENDER_PLUGIN_PATH);
    candidates.emplace_back("libgrain_render.so");
    for (const std::string& path : candidates) {
      void* module = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (module == nullptr) {
        failure += (failure.empty() ? "" : "; ") + std::string(dlerror());
        continue;
      }
      using Entry = const RenderPluginApi* (*)();
      const auto entry = reinterpret_cast<Entry>(dlsym(module, GRAIN_RENDER_PLUGIN_ENTRY));
      const RenderPluginApi* found = entry ? entry() : nullptr;
      if (found != nullptr && found->version == kRenderPluginVersion) {
        api = found;
        return;
      }
      failure += "; " + path + ": not grain's renderer of version " + std::to_string(kRenderPluginVersion);
    }
  });
  if (api == nullptr) {
    throw UserError("the renderer (libgrain_render.so, OSMesa and OpenCV) cannot be loaded: " + failure +
                    " (build the grain_render target, or set GRAIN_RENDER_PLUGIN to its path)");
  }
  return *api;
}

Eigen::Vector2d ProjectToPixel(const Eigen::Vector3d& point, View view, const RenderOptions& options) {
  const camera::Window w = camera::Frame(view, options);
  const Eigen::Vector3d e = camera::Eye(point, view);
  return {(e.x() - w.u0) / (w.u1 - w.u0) * options.width, (w.v1 - e.y()) / (w.v1 - w.v0) * options.height};
}

Image Render(const std::vector<Cloud>& clouds, View view, const RenderOptions& options) {
  return RenderPlugin().render(clouds, view, options);
}

void WritePng(const std::string& path, const Image& image) {
  const RenderPluginApi& plugin = RenderPlugin();
  plugin.write_png(path, image);
  // A picture counts as written when it reads back at its size (a full disk cuts it short).
  int width = 0, height = 0;
  if (!plugin.image_size(path, &width, &height) || width != image.width || height != image.height) {
    std::error_code error;
    std::filesystem::remove(path, error);
    throw UserError(path + ": the picture did not read back whole after writing (disk full?)");
  }
}

Image RenderOverlay(const Positionsd& predicted, const Positionsd& target, View view, const RenderOptions& options) {
  return Render({{&target, kTargetColor}, {&predicted, kPredictedColor}}, view, options);
}

Image SideBySide(const Image& left, const Image& right) {
  GRAIN_CHECK(left.height == right.height);
  constexpr int kGap = 4;
  Image out;
  out.width = left.width + kGap + right.width;
  out.height = left.height;
  out.rgb.assign(static_cast<size_t>(out.width) * out.height * 3, 160);
  for (int row = 0; row < out.height; ++row) {
    uint8_t* line = out.rgb.data() + 3 * static_cast<size_t>(row) * out.width;
    std::copy_n(left.rgb.data() + 3 * static_cast<size_t>(row) * left.width, 3 * left.width, line);
    std::copy_n(right.rgb.data() + 3 * static_cast<size_t>(row) * right.width, 3 * right.width,
                line + 3 * (left.width + kGap));
  }
  return out;
}

Image RenderFrame(const Trajectory& trajectory, int frame, View view, const RenderOptions& options) {
  GRAIN_CHECK(frame >= 0 && frame < static_cast<int>(trajectory.position.size()));
  Eigen::Index sand_count = 0;
  for (int type : trajectory.particle_type) sand_count += type == 0;
  Positionsd sand(sand_count, 3), cup(static_cast<Eigen::Index>(trajectory.particle_type.size()) - sand_count, 3);
  Eigen::Index s = 0, c = 0;
  for (size_t i = 0; i < trajectory.particle_type.size(); ++i) {
    const Eigen::RowVector3d p = trajectory.position[frame].row(static_cast<Eigen::Index>(i)).cast<double>();
    if (trajectory.particle_type[i] == 0) {
      sand.row(s++) = p;
    } else {
      cup.row(c++) = p;
    }
  }
  return Render({{&cup, kCupColor}, {&sand, kSandColor}}, view, options);
}

void WriteVideo(const std::string& path, const Trajectory& trajectory, View view, const RenderOptions& options,
                double fps, int stride) {
  const RenderPluginApi& plugin = RenderPlugin();
  void* video = plugin.open_video(path, options.width, options.height, fps);
  if (video == nullptr) throw UserError(path + ": cannot write the video (OpenCV has no MP4 writer?)");
  try {
    for (size_t t = 0; t < trajectory.position.size(); t += std::max(1, stride)) {
      plugin.write_video_frame(video, RenderFrame(trajectory, static_cast<int>(t), view, options));
    }
  } catch (...) {
    plugin.close_video(video);
    throw;
  }
  plugin.close_video(video);
  // OpenCV's writer reports no failed write: a video counts as written when it reads back
  // with the frames it was given, or it would be stored (and cached) as if it had.
  int frames = 0;
  for (size_t t = 0; t < trajectory.position.size(); t += std::max(1, stride)) ++frames;
  const int read = plugin.count_video_frames(path);
  if (read != frames) {
    std::error_code error;
    std::filesystem::remove(path, error);
    throw UserError(path + ": the video was not written whole (" +
                    (read < 0 ? std::string("it does not open") : std::to_string(read) + " frames") + " of " +
                    std::to_string(frames) + " read back; disk full, or no MP4 encoder)");
  }
}

}  // namespace grain
