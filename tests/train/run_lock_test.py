"""One writer per run folder (issue #24, defect 4): a second `ethead train`
on the same --output, fresh or --resume, exits non-zero naming the folder and
the running writer's pid, and the first run's log and checkpoints come out
whole; the lock file left by a writer killed with -9 does not block a resume.

usage: run_lock_test.py <ethead> <source dir>
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

ethead, src = sys.argv[1], sys.argv[2]
tmp = tempfile.mkdtemp(prefix="ethead-lock-")
data = os.path.join(tmp, "data")
subprocess.check_call([sys.executable, os.path.join(src, "tests/train/make_clips.py"), data, "8", "3"])
run = os.path.join(tmp, "run")
config = os.path.join(src, "tests/common/tiny_run.json")


def cmd(steps, resume=False):
    c = [ethead, "train", "--data", data, "--output", run, "--quiet",
         "--set", "train.log_every=1", "--set", "train.checkpoint_every=5",
         "--set", "train.keep_checkpoints=2", "--set", f"train.steps={steps}"]
    return c + (["--resume"] if resume else ["--config", config])


def checkpoints():
    d = os.path.join(run, "checkpoints")
    return sorted(n for n in os.listdir(d) if ".tmp-" not in n) if os.path.isdir(d) else []


def wait_for(p, pred, what):
    deadline = time.time() + 120
    while time.time() < deadline:
        if pred():
            return
        if p.poll() is not None:
            sys.exit(f"the run ended before {what}: " + p.stderr.read().decode())
        time.sleep(0.05)
    sys.exit(f"no {what} within 120 s")


def train_steps():
    return [json.loads(l)["step"] for l in open(os.path.join(run, "log.jsonl"))
            if json.loads(l)["type"] == "train"]


# 1. A second writer while the first runs: refused, fresh or resuming.
first = subprocess.Popen(cmd(10), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
wait_for(first, lambda: len(checkpoints()) >= 1, "first checkpoint")
os.kill(first.pid, signal.SIGSTOP)  # alive, holding the lock, for as long as the test needs
for second in (cmd(10), cmd(10, resume=True)):
    r = subprocess.run(second, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0, "a second writer ran: " + r.stdout
    want = f"run folder '{run}' is being written by another process (pid {first.pid} on host"
    assert want in r.stderr, r.stderr
os.kill(first.pid, signal.SIGCONT)
assert first.wait() == 0, first.stderr.read().decode()
assert train_steps() == list(range(1, 11)), train_steps()
assert checkpoints() == ["step_00000005", "step_00000010"], checkpoints()

# 2. kill -9 of a resumed run: its lock file stays and does not block.
third = subprocess.Popen(cmd(20, resume=True), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
wait_for(third, lambda: checkpoints()[-1] >= "step_00000015", "checkpoint after step 15")
os.kill(third.pid, signal.SIGKILL)
third.wait()
owner = json.load(open(os.path.join(run, "run.lock")))
assert owner["pid"] == third.pid, owner
r = subprocess.run(cmd(20, resume=True), capture_output=True, text=True, timeout=300)
assert r.returncode == 0, r.stderr
assert train_steps() == list(range(1, 21)), train_steps()
assert checkpoints()[-1] == "step_00000020", checkpoints()
print("run_lock_test: ok")
