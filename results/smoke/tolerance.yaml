# Tolerances of grain's regression gate (scripts/smoke_gate.sh, run by .ci/run): how much
# worse, relatively, a metric of the smoke study may be than results/smoke before it counts
# as a regression (lower is better for every metric; a rollout that diverges where none did
# always counts). Keys cover whole '/'-separated segments; the longest wins.
#
# On this machine the study is bit-identical run to run and between 1 and 2 threads (0 of 44
# metrics changed). The slack is for other CPUs: a build without -march=native (generic
# x86-64, no FMA) moved the baselines by at most 0.1 %, the models' rollout metrics by at
# most 4.6 % (the L_g+r model's mean S_eps on test) and the executed plan's S_eps by 46 %
# (CMA-ES takes another path through the chaotic simulator); results/smoke/README.md.
default: 0.02     # the simulator and the baselines (double precision): 20x the drift seen
evaluate/: 0.15   # the trained models' rollouts: 3x the drift seen
plan/: 3.0        # planning and the plan executed in the MPM (chaotic): up to four times as bad
