#include "runner/pipeline/estimates.h"

#include <cmath>

#include "common/error.h"
#include "common/fields.h"
#include "common/memory.h"
#include "models/gns/checkpoint.h"
#include "models/gns/network.h"

namespace grain {

MpmScene StudyScene(const StudyConfig& study, bool cup_present) {
  MpmScene scene;
  scene.scene = study.scene;
  scene.cup_present = cup_present;
  return scene;
}

StudySize SizeOf(const StudyConfig& study) {
  const MpmSimulator simulator(study.simulator, StudyScene(study));
  StudySize size;
  size.sand = static_cast<double>(simulator.SampleSand().rows());
  size.cup = static_cast<double>(simulator.cup().SurfaceParticles(study.scene.cup.particle_spacing).rows());
  size.substeps_per_frame = simulator.substeps_per_frame();
  return size;
}

void CheckStudyFits(const StudyConfig& study, const std::string& path) {
  try {
    const MpmSimulator simulator(study.simulator, StudyScene(study));  // checks the grid
    const double sand = simulator.SandCountEstimate();
    const double cup = simulator.cup().SurfaceParticleCount(study.scene.cup.particle_spacing);
    const double frames = study.simulator.frames;
    // One simulate job: its state and recorded frames (SampleSand checks them too). The
    // messages name every key the figure follows from.
    const std::string sand_keys = FormatNumber(std::round(sand)) + " sand particles (simulator.dx " +
                                  FormatNumber(study.simulator.dx) + ", simulator.particles_per_cell " +
                                  std::to_string(study.simulator.particles_per_cell) + ", simulator.fill_height " +
                                  FormatNumber(study.simulator.fill_height) + ")";
    CheckFitsInMemory(simulator.SandBytesEstimate(),
                      "a simulate job of about " + sand_keys + " over " + FormatNumber(frames) + " simulator.frames");
    const DatasetConfig& d = study.dataset;
    const double trajectories = 4.0 * d.per_family + d.noise_only + d.no_cup;
    CheckFitsInMemory(trajectories * frames * (sand + cup) * 3 * sizeof(float),
                      "the training split: " + FormatNumber(trajectories) + " trajectories (dataset.per_family " +
                          std::to_string(d.per_family) + ", noise_only " + std::to_string(d.noise_only) + ", no_cup " +
                          std::to_string(d.no_cup) + ") of " + FormatNumber(frames) + " simulator.frames of about " +
                          sand_keys + " and " + FormatNumber(std::round(cup)) +
                          " cup particles (scene.cup.particle_spacing " +
                          FormatNumber(study.scene.cup.particle_spacing) + ")");
  } catch (const UserError& e) {
    throw UserError(path + ": " + e.what());
  }
}

namespace {
constexpr double kProcessBytes = 256.0 * (1 << 20);  // the binary, its libraries, buffers
}  // namespace

double SimulateJobMemoryBytes(const StudyConfig& study) {
  return kProcessBytes + MpmSimulator(study.simulator, StudyScene(study)).SandBytesEstimate();
}

double DatasetReaderMemoryBytes(const StudyConfig& study) {
  const MpmSimulator simulator(study.simulator, StudyScene(study));
  const double particles =
      simulator.SandCountEstimate() + simulator.cup().SurfaceParticleCount(study.scene.cup.particle_spacing);
  const DatasetConfig& d = study.dataset;
  const double trajectories = 4.0 * d.per_family + d.noise_only + d.no_cup + d.valid + d.test + d.targets;
  // Positions as floats, read once and held once more while converted or rolled out.
  return kProcessBytes + 2 * trajectories * study.simulator.frames * particles * 3 * sizeof(float);
}

double MpmSeconds(double sand, double substeps_per_frame, double frames) {
  return sand * substeps_per_frame * frames / kMpmParticleSubstepsPerSecond;
}

double SinkhornSeconds(double sand) { return kSinkhornSeconds1360 * std::pow(sand / 1360.0, 2); }

double ForwardSeconds(const ModelConfig& model, double particles) {
  const double per_particle = model.graph.max_neighbours > 0 ? model.graph.max_neighbours : 30;
  return NetworkForwardFlops(ShapeOf(model), particles, per_particle * particles) / kGnsFlopsPerSecond;
}

}  // namespace grain
