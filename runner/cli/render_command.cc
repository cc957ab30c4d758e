// `grain render`: one frame of a dataset split or rollout file as a PNG.
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>

#include <CLI/CLI.hpp>

#include "common/error.h"
#include "formats/atomic_file.h"
#include "formats/dataset.h"
#include "reports/render.h"
#include "runner/cli/commands.h"

namespace grain {
namespace {

constexpr int kLastFrame = std::numeric_limits<int>::min();  // --frame not given

struct RenderFlags {
  std::string input, view = "front", out;
  int index = 0, frame = kLastFrame, width = 800, height = 600;
};

int RunRenderCommand(RenderFlags f) {
  if (f.view != "front" && f.view != "top") throw UserError("--view " + f.view + ": valid: front, top");
  // A dataset folder means its test split.
  if (std::filesystem::is_directory(f.input)) f.input = (std::filesystem::path(f.input) / "test.h5").string();
  RequireReadableFile(f.input, "a split or rollout file (HDF5)");
  // A split of a dataset folder (metadata.json beside it) is read with the dataset's checks, as
  // rollout and evaluate read it (issue 37); a rollout file on its own as written.
  const std::filesystem::path file(f.input);
  const std::string name = file.stem().string();
  const bool in_dataset = std::filesystem::is_regular_file(file.parent_path() / "metadata.json") &&
                          (name == "train" || name == "valid" || name == "test" || name == "targets");
  const std::vector<Trajectory> split =
      in_dataset ? ReadDatasetSplit(file.parent_path().string(), name) : ReadSplit(f.input);
  if (f.index < 0 || f.index >= static_cast<int>(split.size())) {
    throw UserError("--index " + std::to_string(f.index) + ": " + f.input + " has " + std::to_string(split.size()) +
                    " trajectories");
  }
  const Trajectory& t = split[f.index];
  const int frames = static_cast<int>(t.position.size());
  if (frames == 0) throw UserError(f.input + ": trajectory " + std::to_string(f.index) + " has no frames");
  const int frame = f.frame == kLastFrame ? frames - 1 : f.frame;
  if (frame < 0 || frame >= frames) {
    throw UserError("--frame " + std::to_string(frame) + ": the trajectory has " + std::to_string(frames) +
                    " frames (valid: 0.." + std::to_string(frames - 1) + ")");
  }
  RenderOptions options;
  options.width = f.width;
  options.height = f.height;
  const Image image = RenderFrame(t, frame, f.view == "front" ? View::kFront : View::kTop, options);
  WritePng(f.out, image);
  std::cout << f.out << ": frame " << frame << " of " << frames << ", " << t.particle_type.size() << " particles, "
            << f.view << " view" << std::endl;
  return 0;
}

}  // namespace

Command AddRenderCommand(CLI::App* app) {
  auto f = std::make_shared<RenderFlags>();
  CLI::App* render = app->add_subcommand("render", "render one frame of a dataset split or rollout (.h5) as a PNG");
  render->add_option("input", f->input, "a split or rollout file (.h5), or a dataset folder (its test.h5)")->required();
  render->add_option("--index", f->index, "trajectory in the file (default 0)");
  render->add_option("--frame", f->frame, "frame (default the last)");
  render->add_option("--view", f->view, "front or top (default front)");
  render->add_option("--width", f->width, "pixels (default 800)")->check(CLI::Range(16, 8192));
  render->add_option("--height", f->height, "pixels (default 600)")->check(CLI::Range(16, 8192));
  render->add_option("--out", f->out, "the PNG to write")->required();
  return {render, [f] { return RunRenderCommand(*f); }};
}

}  // namespace grain
