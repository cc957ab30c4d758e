#include "runner/estimates.h"

#include <cmath>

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

double MpmSeconds(double sand, double substeps_per_frame, double frames) {
  return sand * substeps_per_frame * frames / kMpmParticleSubstepsPerSecond;
}

double SinkhornSeconds(double sand) { return kSinkhornSeconds1360 * std::pow(sand / 1360.0, 2); }

double ForwardSeconds(const ModelConfig& model, double particles) {
  const double per_particle = model.graph.max_neighbours > 0 ? model.graph.max_neighbours : 30;
  return NetworkForwardFlops(ShapeOf(model), particles, per_particle * particles) / kGnsFlopsPerSecond;
}

}  // namespace grain
