// Issue 35's diagnostic of the unrolled loss (results/containment/README.md, round 14): the
// mean k-step unrolled loss (models/gns/unroll.h, k = 1..3, no noise, no weights) of a
// trained model over 40 random samples of a dataset's train split, against the raw truth
// and bounded (train.unroll_target: bounded), and the worst sample's grains by position
// error. Not part of the build; from the repository root after cmake --build build:
//   g++ -std=c++20 -O3 -march=native -fopenmp -I. -I/usr/include/eigen3 -I/usr/include/hdf5/serial \
//     bench/diagnostics/unroll_loss.cc build/models/gns/libgrain_gns.a \
//     build/formats/libgrain_formats.a build/metrics/libgrain_metrics.a build/scene/libgrain_scene.a \
//     build/common/libgrain_common.a -L/usr/lib/x86_64-linux-gnu/hdf5/serial -lhdf5 -lhdf5_cpp -o /tmp/unroll_diag
//   OMP_NUM_THREADS=2 /tmp/unroll_diag STORE/train/<hash>/model.safetensors STORE/dataset/<hash>
#include <algorithm>
#include <cstdio>
#include <random>

#include "formats/dataset.h"
#include "models/gns/checkpoint.h"
#include "models/gns/cup_frame.h"
#include "models/gns/unroll.h"
using namespace grain;
int main(int argc, char** argv) {
  const LoadedCheckpoint ck = LoadCheckpoint(argv[1]);
  const std::vector<Trajectory> train = ReadDatasetSplit(argv[2], "train");
  const LearnedSimulator& m = ck.model;
  const int C = m.features.C;
  std::mt19937_64 g(3);
  const int kmax = 3;
  std::printf("acc_std %g %g %g lower %g %g %g upper %g %g %g\n", m.acc_std(0), m.acc_std(1), m.acc_std(2),
              m.features.lower(0), m.features.lower(1), m.features.lower(2), m.features.upper(0), m.features.upper(1),
              m.features.upper(2));
  std::vector<double> tot(kmax + 1, 0), totb(kmax + 1, 0);
  int samples = 0;
  double worst = 0;
  size_t wk = 0;
  int wt = 0;
  for (int s = 0; s < 40; ++s) {
    const size_t k = std::uniform_int_distribution<size_t>(0, train.size() - 1)(g);
    const int frames = train[k].position.size();
    const int t = std::uniform_int_distribution<int>(C, frames - 2 - kmax)(g);
    std::vector<Positionsf> hist(train[k].position.begin() + t - C, train[k].position.begin() + t + 1);
    Positionsf off = Positionsf::Zero(hist.back().rows(), 3);
    for (int kk = 1; kk <= kmax; ++kk) {
      const double a =
          UnrolledLoss<float>(m, m.network, train[k], t, hist, kk, off, {}, nullptr, nullptr, nullptr, false);
      const double b =
          UnrolledLoss<float>(m, m.network, train[k], t, hist, kk, off, {}, nullptr, nullptr, nullptr, true);
      tot[kk] += a;
      totb[kk] += b;
      if (kk == kmax && b > worst) {
        worst = b;
        wk = k;
        wt = t;
      }
    }
    ++samples;
  }
  for (int kk = 1; kk <= kmax; ++kk)
    std::printf("k=%d mean truth %g bounded %g\n", kk, tot[kk] / samples, totb[kk] / samples);
  std::printf("worst bounded %g traj %zu t %d\n", worst, wk, wt);
  // per-grain errors along the worst
  const Trajectory& tr = train[wk];
  std::vector<Positionsf> frames(tr.position.begin() + wt - C, tr.position.begin() + wt + 1);
  for (int j = 0; j < kmax; ++j) {
    std::vector<Positionsf> in(frames.end() - (C + 1), frames.end());
    CupMotion mo;
    const bool hc = CupMotionAt(tr, wt + j, &mo, m.PastPoses());
    StepTape<float> tape;
    Positionsf nxt =
        StepForward(m, m.network, in, Positionsf(tr.position[wt + j + 1]), tr.particle_type, hc ? &mo : nullptr, &tape);
    frames.push_back(nxt);
    const Positionsf& truth = tr.position[wt + j + 1];
    std::vector<std::pair<double, int>> e;
    for (int i = 0; i < nxt.rows(); ++i)
      if (tr.particle_type[i] == 0) {
        double q = 0;
        const double c = (j + 1) * (j + 2) / 2.0;
        for (int d = 0; d < 3; ++d) {
          double ep = nxt(i, d) - std::clamp<float>(truth(i, d), m.features.lower(d), m.features.upper(d));
          q += ep * ep / (c * c * m.acc_std(d) * m.acc_std(d));
        }
        e.push_back({q, i});
      }
    std::sort(e.rbegin(), e.rend());
    std::printf("step %d top grains:\n", j + 1);
    for (int r = 0; r < 5; ++r) {
      int i = e[r].second;
      std::printf("  i %d q %.3g pred %.4f %.4f %.4f truth %.4f %.4f %.4f prev %.4f %.4f %.4f\n", i, e[r].first,
                  nxt(i, 0), nxt(i, 1), nxt(i, 2), truth(i, 0), truth(i, 1), truth(i, 2), tr.position[wt + j](i, 0),
                  tr.position[wt + j](i, 1), tr.position[wt + j](i, 2));
    }
  }
}
