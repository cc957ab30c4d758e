#pragma once
// The renderer as a plugin (issue 11, start-up): OSMesa and OpenCV's image and video
// writers load 200-odd shared libraries (LLVM, FFmpeg, GDAL...), 0.13 s at every start of
// `grain`. They live in the module libgrain_render.so (render_gl.cc), which reports/render.cc
// loads with dlopen on the first picture, so that commands that draw nothing start without
// them. Internal to reports/.
#include <string>
#include <vector>

#include "reports/render.h"

namespace grain {

constexpr int kRenderPluginVersion = 2;  // bumped when the table changes

// The module's functions. They throw UserError as the functions of render.h say.
struct RenderPluginApi {
  int version = kRenderPluginVersion;
  Image (*render)(const std::vector<Cloud>& clouds, View view, const RenderOptions& options) = nullptr;
  void (*write_png)(const std::string& path, const Image& image) = nullptr;
  // A video writer: opened (nullptr when no MP4 writer works), fed images of its size, closed.
  void* (*open_video)(const std::string& path, int width, int height, double fps) = nullptr;
  void (*write_video_frame)(void* video, const Image& image) = nullptr;
  void (*close_video)(void* video) = nullptr;
  // Read back: a video's decodable frames (-1 when it does not open), a picture's size
  // (false when it does not decode).
  int (*count_video_frames)(const std::string& path) = nullptr;
  bool (*image_size)(const std::string& path, int* width, int* height) = nullptr;
};

// The module's entry point, by this name.
#define GRAIN_RENDER_PLUGIN_ENTRY "grain_render_plugin"
extern "C" const RenderPluginApi* grain_render_plugin();

// The loaded module (loaded once): $GRAIN_RENDER_PLUGIN, else the module this build made,
// else libgrain_render.so on the library path. Throws UserError naming what it tried.
const RenderPluginApi& RenderPlugin();

}  // namespace grain
