import os, subprocess, sys, time, glob, shutil, signal
grain, plugin = sys.argv[1], sys.argv[2]
out = "/tmp/zombie_out_" + os.path.basename(grain)
shutil.rmtree(out, ignore_errors=True)
tiny = ("--set simulator.settle_frames=5 --set simulator.frames=10 --set sweep.base.train.steps=1000 "
        "--set sweep.base.train.steps_per_epoch=10 --set planning.problem.horizon=6 --set planning.planner.iterations=1 "
        "--set planning.planner.budget=9 --set sweep.base.train.checkpoint_every=20").split()
cmd = [grain, "--threads", "1", "run", "configs/smoke.yaml", "--out", out, "--jobs", "1"] + tiny
env = dict(os.environ, GRAIN_RENDER_PLUGIN=plugin)
a = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
for _ in range(6000):
    logs = glob.glob(out + "/store/train/.tmp-*/job.log")
    if any("saved the training state" in open(l).read() for l in logs):
        break
    time.sleep(0.02)
os.kill(a.pid, signal.SIGKILL)  # not reaped yet
b = subprocess.run(cmd, capture_output=True, text=True, env=env)
a.wait()
resumed = sum("resumed from the training state" in open(l).read() for l in glob.glob(out + "/store/train/*/job.log"))
left = glob.glob(out + "/store/train/.tmp-*")
print(os.path.basename(grain), "survivor exit", b.returncode, "train jobs resumed:", resumed, "temporary folders left:", len(left))
