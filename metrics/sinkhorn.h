#pragma once
// Debiased Sinkhorn divergence between point clouds, with GeomLoss's
// SamplesLoss("sinkhorn", backend="tensorized") semantics (docs/reference.md, "Metrics";
// Feydy et al. 2019). The paper's planning cost (Sec. III-C, Eq. (8)) and its ablation and
// Table I figures are this divergence with p = 2, blur = 0.05, scaling = 0.5.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/fields.h"
#include "common/positions.h"

namespace grain {

struct SinkhornOptions {
  int p = 2;                         // ground cost: 1 for |x-y|, 2 for |x-y|^2 / 2
  double blur = 0.05;                // m; the final temperature is epsilon = blur^p. Smaller is closer
                                     // to exact OT and takes more epsilon steps
  double scaling = 0.5;              // ratio between successive epsilon^(1/p); closer to 1 takes more
                                     // steps and converges better
  bool debias = true;                // true: OT(a,b) - OT(a,a)/2 - OT(b,b)/2, zero for equal clouds;
                                     // false: the entropic OT cost OT_eps(a,b) alone
  double marginal_tolerance = 0;     // 0: GeomLoss (one pass per epsilon). > 0: then Sinkhorn
                                     // iterations at blur^p until the plans' marginals are
                                     // within this (L1, both sides) of the weights, like
                                     // POT's stopThr (an L2 norm of one side):
                                     // converged values, slower
  int max_final_iterations = 10000;  // cap on those extra iterations

  bool IsValid(std::string* why) const { return FieldsValid(*this, why); }

  template <class Self, class Visitor>
  static void Fields(Self& self, Visitor& v) {
    v.Field("p", self.p, "ground cost exponent: 1 for |x-y|, 2 for |x-y|^2/2", Bounds::OneOf({1, 2}));
    v.Field("blur", self.blur, "final blur radius in metres; epsilon = blur^p", Bounds::Positive());
    v.Field("scaling", self.scaling, "epsilon-scaling ratio per step", Bounds::Open(0, 1));
    v.Field("debias", self.debias, "subtract the self-transport terms (Sinkhorn divergence)");
    v.Field("marginal_tolerance", self.marginal_tolerance,
            "0 = GeomLoss; > 0 = iterate at the final epsilon until the plans' marginals "
            "are this close (L1) to the weights",
            Bounds::AtLeast(0));
    v.Field("max_final_iterations", self.max_final_iterations, "cap on the iterations at the final epsilon",
            Bounds::AtLeast(1));
  }
};

struct SinkhornResult {
  double value = 0;              // the divergence (or OT_eps without debias)
  double diameter = 0;           // m; bounding-box diagonal of both clouds together
  std::vector<double> epsilons;  // the epsilon schedule, coarse to fine
  int final_iterations = 0;      // iterations at the final epsilon beyond the schedule
  double marginal_error = 0;     // L1 marginal error of the plans when they stopped (0
                                 // when marginal_tolerance is 0: not measured)
  bool converged = true;         // false when max_final_iterations stopped them first
  double transport_cost = 0;     // <pi, C> of the a-b plan of the last step (POT's
                                 // sinkhorn2 value when converged, with C = M/2 for p = 2)
  Eigen::VectorXd f_ba;          // [N] dual potential on x of OT(a,b), at eps = blur^p
  Eigen::VectorXd g_ab;          // [M] dual potential on y of OT(a,b)
  Eigen::VectorXd f_aa;          // [N] potential of OT(a,a); empty without debias
  Eigen::VectorXd g_bb;          // [M] potential of OT(b,b); empty without debias
  Positionsd gradient;           // [N,3] d value / d x, when asked for; else empty
};

// The Sinkhorn divergence between x (weights a) and y (weights b).
// Requires: x, y non-empty with finite coordinates; a, b of sizes N, M, non-negative, with
// equal positive sums (to 1e-9 relative); options valid. Throws UserError otherwise.
// With `gradient`, also returns d value / d x (envelope theorem, as GeomLoss's autograd).
SinkhornResult SinkhornDivergence(const Positionsd& x, const Eigen::VectorXd& a, const Positionsd& y,
                                  const Eigen::VectorXd& b, const SinkhornOptions& options, bool gradient = false);

// Uniform weights 1/N and 1/M.
SinkhornResult SinkhornDivergence(const Positionsd& x, const Positionsd& y, const SinkhornOptions& options,
                                  bool gradient = false);

// The norm of the bounding box diagonal of both clouds together (GeomLoss's diameter).
// Requires: x and y non-empty.
double BoundingDiameter(const Positionsd& x, const Positionsd& y);

// GeomLoss's epsilon schedule: [diameter^p] + exp(arange(p ln diameter, p ln blur,
// p ln scaling)) + [blur^p].
std::vector<double> EpsilonSchedule(int p, double diameter, double blur, double scaling);

}  // namespace grain
