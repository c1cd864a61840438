"""kill -9 during `ethead train`, then --resume: the step count and the loss
curve continue, and no checkpoint folder is ever half written.

usage: kill_resume_test.py <ethead> <source dir>
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

ethead, src = sys.argv[1], sys.argv[2]
tmp = tempfile.mkdtemp(prefix="ethead-kill-")
subprocess.check_call([sys.executable, os.path.join(src, "tests/train/make_clips.py"),
                       os.path.join(tmp, "data"), "8", "3"])
run = os.path.join(tmp, "run")
steps = 60
common = ["--set", "train.log_every=1", "--set", "train.checkpoint_every=7",
          "--set", "train.keep_checkpoints=2", "--set", f"train.steps={steps}"]
cmd = [ethead, "train", "--config", os.path.join(src, "tests/common/tiny_run.json"),
       "--data", os.path.join(tmp, "data"), "--output", run, "--quiet"] + common


def checkpoints():
    d = os.path.join(run, "checkpoints")
    return sorted(os.listdir(d)) if os.path.isdir(d) else []


def check_complete():
    for name in checkpoints():
        path = os.path.join(run, "checkpoints", name)
        if ".tmp-" in name:
            continue  # an unfinished write under its temporary name: never used
        for f in ("model.safetensors", "optimizer.safetensors", "config.json", "state.json"):
            assert os.path.getsize(os.path.join(path, f)) > 0, (path, f)
        json.load(open(os.path.join(path, "state.json")))


p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
deadline = time.time() + 300
killed_after = None
while time.time() < deadline:
    names = [n for n in checkpoints() if ".tmp-" not in n]
    if any(n >= "step_00000021" for n in names):
        os.kill(p.pid, signal.SIGKILL)
        killed_after = names[-1]
        break
    if p.poll() is not None:
        sys.exit("training ended before it could be killed: " + p.stderr.read().decode())
    time.sleep(0.05)
p.wait()
assert killed_after, "no checkpoint within 300 s"
check_complete()
log = [json.loads(l) for l in open(os.path.join(run, "log.jsonl")) if l.strip().endswith("}")]
before = [r for r in log if r["type"] == "train"]
assert before, "nothing logged before the kill"

# Resume with the run's own config (no --config).
r = subprocess.run([ethead, "train", "--resume", "--data", os.path.join(tmp, "data"),
                    "--output", run, "--quiet"], capture_output=True, text=True)
assert r.returncode == 0, r.stderr
check_complete()
log = [json.loads(l) for l in open(os.path.join(run, "log.jsonl"))]
train = [r for r in log if r["type"] == "train"]
got = [r["step"] for r in train]
assert got == list(range(1, steps + 1)), got
resumed_at = int(killed_after.split("_")[1])
# The records up to the checkpoint are the first run's, unchanged.
for a, b in zip(before[:resumed_at], train[:resumed_at]):
    assert a == b, (a, b)
final = [n for n in checkpoints() if ".tmp-" not in n]
assert final[-1] == f"step_{steps:08d}", final
assert len(final) <= 2, final
print(f"kill_resume_test: ok (killed after {killed_after}, resumed to step {steps})")
