"""The bad-input suite: every `ethead` command given what a careless or hostile user gives it
(docs/reliability.md). Each case asserts

- the exit code,
- that the message names the file (or option) and the problem,
- that nothing was created, deleted, changed or left half-written: the whole test tree (the
  fixtures included) is snapshotted (paths, types, sizes, SHA-256) before and after; cases
  that succeed check what they wrote instead.

A full disk is a small tmpfs mounted in a private mount namespace (`unshare -m`, needs
CAP_SYS_ADMIN); without it, a file-size limit (RLIMIT_FSIZE, SIGXFSZ ignored) stands in. A
read-only folder is a tmpfs remounted read-only in that namespace (running as root, chmod
would not stop a write); without a namespace and as a non-root user, chmod 555.

The fixtures are made once: the synthetic FLAME model, four short clips
(tests/train/make_clips.py) and a tiny checkpoint (tests/common/tiny_run.json, 2 steps).

usage: bad_inputs.py <ethead> <source dir> [--list] [--only SUBSTRING] [--keep]
"""
import hashlib
import json
import os
import resource
import shutil
import signal
import stat
import struct
import subprocess
import sys
import tempfile
import time
import wave
import zipfile

import numpy as np

ethead, src = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
only = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else None
keep = "--keep" in sys.argv
TIMEOUT = float(os.environ.get("BAD_INPUTS_TIMEOUT", "60"))
root = tempfile.mkdtemp(prefix="ethead-bad-")
fx = os.path.join(root, "fx")  # fixtures, shared by the cases (and snapshotted with them)
env = dict(os.environ, ETHEAD_LOG_LEVEL="warn", OMP_NUM_THREADS="1")
started = time.time()


def run(args, cwd=None, wrap=None, preexec=None, timeout=TIMEOUT):
    cmd = [ethead] + [str(a) for a in args]
    if wrap:
        cmd = wrap(cmd)
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd or root, env=env,
                           preexec_fn=preexec, timeout=timeout)
        return r.returncode, r.stdout + r.stderr
    except subprocess.TimeoutExpired as e:
        out = (e.stdout or b"").decode(errors="replace") + (e.stderr or b"").decode(errors="replace")
        return "timeout", out


def must(args):
    rc, out = run(args, timeout=600)
    if rc != 0:
        sys.exit(f"fixture {' '.join(map(str, args))} failed ({rc}):\n{out}")
    return out


def snapshot(top=root):
    snap = {}
    for d, dirs, files in os.walk(top):
        for name in dirs + files:
            p = os.path.join(d, name)
            rel = os.path.relpath(p, top)
            st = os.lstat(p)
            if stat.S_ISLNK(st.st_mode):
                snap[rel] = ("link", os.readlink(p))
            elif stat.S_ISREG(st.st_mode) and name == "run.lock":
                # A run folder's lock holds its current writer's pid: rewritten by every
                # writer that takes it, so only its presence is compared.
                snap[rel] = ("lock",)
            elif stat.S_ISREG(st.st_mode):
                with open(p, "rb") as f:
                    snap[rel] = ("file", st.st_size, hashlib.sha256(f.read()).hexdigest())
            elif stat.S_ISDIR(st.st_mode):
                snap[rel] = ("dir",)
            else:
                snap[rel] = ("special", stat.S_IFMT(st.st_mode))
        # do not descend into symlinked folders (loops)
        dirs[:] = [x for x in dirs if not os.path.islink(os.path.join(d, x))]
    return snap


def diff(a, b):
    out = []
    for k in sorted(set(a) | set(b)):
        if k not in b:
            out.append(f"deleted {k}")
        elif k not in a:
            out.append(f"created {k}")
        elif a[k] != b[k]:
            out.append(f"changed {k}")
    return out


# --- fixtures ------------------------------------------------------------------------------
os.makedirs(fx)
must(["flame-synth", "--output", f"{fx}/flame"])
FLAME, REGIONS = f"{fx}/flame/model.npz", f"{fx}/flame/regions.npz"
subprocess.check_call([sys.executable, os.path.join(src, "tests/train/make_clips.py"),
                       f"{fx}/data", "4", "0", "1.0", "1.4"])
CLIPS = sorted(os.path.join(d, f)[:-4] for d, _, fs in os.walk(f"{fx}/data") for f in fs
               if f.endswith(".wav"))
CLIP = CLIPS[0]
WAV, SEQ = CLIP + ".wav", CLIP + ".npz"
CLIP_NAME = os.path.basename(CLIP)
TINY = os.path.join(src, "tests/common/tiny_run.json")
must(["train", "--config", TINY, "--data", f"{fx}/data", "--output", f"{fx}/run",
      "--set", "train.steps=2", "--set", "train.checkpoint_every=2", "--quiet"])
RUN = f"{fx}/run"
FAST = ["--sampler", "ddim", "--steps", "2", "--device", "cpu"]
has = {c: run([c, "--help"])[0] == 0 for c in ("render", "synth")}
has["synth"] = has["synth"] and "--speakers" in run(["synth", "--help"])[1]
if has["render"]:  # the renderer needs EGL: probe it once
    rc, out = run(["render", "--flame", FLAME, "--input", SEQ, "--size", "32", "--output",
                   f"{root}/probe.mp4"])
    has["render"] = rc == 0
    if os.path.exists(f"{root}/probe.mp4"):
        os.remove(f"{root}/probe.mp4")


def seq_arrays(frames=20, **over):
    a = dict(exp=np.zeros((frames, 50), np.float32), jaw=np.zeros((frames, 3), np.float32),
             neck=np.zeros((frames, 3), np.float32), shape=np.zeros(100, np.float32),
             fps=np.array(25.0))
    a.update(over)
    return a


def write_wav(path, rate=16000, seconds=1.0):
    n = int(rate * seconds) if rate < 10 ** 6 else 1600
    with wave.open(path, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes((0.1 * np.sin(np.arange(n) * 0.05) * 32767).astype("<i2").tobytes())
    if rate != 16000:  # patch the header's rate (and byte rate) as a corrupt file has it
        with open(path, "r+b") as f:
            f.seek(24)
            f.write(struct.pack("<II", rate, (rate * 2) & 0xffffffff))


# --- faults: full disk and read-only folders ------------------------------------------------
def probe_namespace():
    d = tempfile.mkdtemp(dir=root)
    try:
        r = subprocess.run(["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o size=16k tmpfs '{d}'"],
                           capture_output=True)
        return r.returncode == 0
    except FileNotFoundError:
        return False
    finally:
        os.rmdir(d)


NAMESPACE = probe_namespace()
ROOT_USER = os.geteuid() == 0
FAULTS = "tmpfs in a mount namespace" if NAMESPACE else (
    "RLIMIT_FSIZE; chmod 555" if not ROOT_USER else "RLIMIT_FSIZE; read-only cases skipped")


def tmpfs_wrap(mount, listing, readonly=False, prefill=None):
    """Runs the command with a 64 KiB tmpfs at `mount` (filled up first, so the disk is full,
    or remounted read-only); what the tmpfs holds afterwards is written to `listing`."""
    def wrap(cmd):
        q = " ".join("'" + c.replace("'", "'\\''") + "'" for c in cmd)
        fill = ("dd if=/dev/zero of=\"$M/fill\" bs=4k 2>/dev/null; " if not readonly else "")
        pre = f"{prefill}; " if prefill else ""
        ro = "mount -o remount,ro \"$M\"; " if readonly else ""
        script = (f"M='{mount}'; mount -t tmpfs -o size=64k tmpfs \"$M\" || exit 99; {pre}{fill}"
                  f"{ro}{q}; rc=$?; (cd \"$M\" && find . | sort) > '{listing}'; exit $rc")
        return ["unshare", "-m", "sh", "-c", script]
    return wrap


def fsize_limit(limit):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


# --- cases ---------------------------------------------------------------------------------
cases, results = [], []


def case(command, name, args, expect, rc=1, setup=None, check=None, fault=None, known=None,
         leaves=()):
    """`known`: a defect owned elsewhere, reported as KNOWN instead of failing the suite.
    `leaves`: paths below the case's folder a failing command may create (a run folder)."""
    cases.append(dict(command=command, name=name, args=args, expect=expect, rc=rc, setup=setup,
                      check=check, fault=fault, known=known, leaves=leaves))


def work(c):
    w = os.path.join(root, "w", f"{len(results):03d}")
    os.makedirs(w)
    return w


def mkfifo(path):
    os.mkfifo(path)
    return path


def user_folder(path, files=("notes.txt",)):
    os.makedirs(path, exist_ok=True)
    for f in files:
        with open(os.path.join(path, f), "w") as fh:
            fh.write("the user's own file\n")
    return path


def npz(path, **arrays):
    np.savez(path, **arrays)
    return path


# info
case("info", "unknown option", lambda w: ["info", "--bogus"], ["unknown option --bogus"])
case("info", "--threads 0", lambda w: ["info", "--threads", "0"],
     ["--threads must be in [1, 4096], got 0"])
case("info", "--threads -3", lambda w: ["info", "--threads", "-3"], ["--threads", "got -3"])

# features
case("features", "missing input", lambda w: ["features", "--input", f"{w}/nope.wav", "--output",
                                            f"{w}/o.npz"], ["nope.wav", "does not exist"])
case("features", "FIFO as --input",
     lambda w: ["features", "--input", mkfifo(f"{w}/pipe.wav"), "--output", f"{w}/o.npz"],
     ["pipe.wav", "FIFO"])
case("features", "FIFO inside the input folder",
     lambda w: (os.makedirs(f"{w}/in"), shutil.copy(WAV, f"{w}/in/a.wav"),
                mkfifo(f"{w}/in/b.wav"), ["features", "--input", f"{w}/in", "--output",
                                          f"{w}/out"])[-1], ["b.wav", "FIFO"])
case("features", "garbage audio",
     lambda w: (open(f"{w}/junk.wav", "wb").write(os.urandom(3000)),
                ["features", "--input", f"{w}/junk.wav", "--output", f"{w}/o.npz"])[-1],
     ["junk.wav", "unsupported or unreadable audio"])
case("features", "0-byte audio",
     lambda w: (open(f"{w}/empty.wav", "wb").close(),
                ["features", "--input", f"{w}/empty.wav", "--output", f"{w}/o.npz"])[-1],
     ["empty.wav"])
case("features", "sample rate 2^31-1 in the header",
     lambda w: (write_wav(f"{w}/rate.wav", 2 ** 31 - 1),
                ["features", "--input", f"{w}/rate.wav", "--output", f"{w}/o.npz"])[-1],
     ["rate.wav", "sample rate 2147483647 Hz is outside"])
case("features", "output is the input",
     lambda w: (shutil.copy(WAV, f"{w}/a.wav"),
                ["features", "--input", f"{w}/a.wav", "--output", f"{w}/a.wav"])[-1],
     ["a.wav", "is the input"])
case("features", "output folder is someone else's",
     lambda w: (user_folder(f"{w}/mine"),
                ["features", "--input", f"{fx}/data", "--output", f"{w}/mine"])[-1],
     ["mine", "not written by ethead"])
case("features", "output folder is the input folder",
     lambda w: ["features", "--input", f"{fx}/data", "--output", f"{fx}/data"],
     ["data", "is the input"])
case("features", "config integer 2^63",
     lambda w: ["features", "--input", WAV, "--output", f"{w}/o.npz", "--set",
                "mel.n_fft=9223372036854775808"],
     ["mel.n_fft", "9223372036854775808", "outside the integer range"])


def loop_check(w):
    out = sorted(os.path.relpath(os.path.join(d, f), f"{w}/out")
                 for d, _, fs in os.walk(f"{w}/out") for f in fs)
    assert out == [".ethead-output", "a.npz"], out


case("features", "symlink loop in the input folder (walked once)",
     lambda w: (os.makedirs(f"{w}/in"), shutil.copy(WAV, f"{w}/in/a.wav"),
                os.symlink("..", f"{w}/in/loop"),
                ["features", "--input", f"{w}/in", "--output", f"{w}/out"])[-1],
     ["1 of 1 file(s)"], rc=0, check=loop_check)

# embed
case("embed", "missing weights",
     lambda w: ["embed", "--model", "wavlm", "--weights", f"{w}/none.safetensors", "--input",
                WAV, "--output", f"{w}/o.npz"], ["none.safetensors"])
case("embed", "garbage weights",
     lambda w: (open(f"{w}/w.safetensors", "wb").write(b"\xff" * 64),
                open(f"{w}/config.json", "w").write("{}"),
                ["embed", "--model", "wavlm", "--weights", f"{w}/w.safetensors", "--input",
                 WAV, "--output", f"{w}/o.npz"])[-1], ["w.safetensors"])
case("embed", "unknown model",
     lambda w: ["embed", "--model", "bogus", "--weights", f"{w}/w.safetensors", "--input", WAV,
                "--output", f"{w}/o.npz"], ["bogus"])

# flame-synth
case("flame-synth", "over a folder holding a real model",
     lambda w: (user_folder(f"{w}/flame", ("model.npz",)),
                ["flame-synth", "--output", f"{w}/flame"])[-1],
     ["flame", "not written by ethead"])
case("flame-synth", "output is a file",
     lambda w: (open(f"{w}/f", "w").write("x"), ["flame-synth", "--output", f"{w}/f"])[-1],
     ["f' exists and is a file"])

# export
EXP = ["export", "--flame", FLAME]
case("export", "obj into someone else's folder (data loss before)",
     lambda w: (user_folder(f"{w}/v"), EXP + ["--input", SEQ, "--output", f"{w}/v", "--format",
                                               "obj"])[-1], ["v'", "not written by ethead"])
case("export", "obj over an existing file",
     lambda w: (open(f"{w}/v.txt", "w").write("keep"),
                EXP + ["--input", SEQ, "--output", f"{w}/v.txt", "--format", "obj"])[-1],
     ["v.txt", "exists and is a file"])
case("export", "obj into the folder holding the input",
     lambda w: (shutil.copy(SEQ, f"{w}/s.npz"),
                EXP + ["--input", f"{w}/s.npz", "--output", w, "--format", "obj"])[-1],
     ["s.npz", "holds the input"])
case("export", "0-byte .npz",
     lambda w: (open(f"{w}/s.npz", "wb").close(),
                EXP + ["--input", f"{w}/s.npz", "--output", f"{w}/o.npy"])[-1],
     ["s.npz", "empty file (0 bytes)"])
case("export", "NaN in exp",
     lambda w: (npz(f"{w}/s.npz", **seq_arrays(exp=np.full((20, 50), np.nan, np.float32))),
                EXP + ["--input", f"{w}/s.npz", "--output", f"{w}/o.npy"])[-1],
     ["s.npz", "'exp'", "NaN"])
case("export", "missing member",
     lambda w: (npz(f"{w}/s.npz", exp=np.zeros((5, 50), np.float32)),
                EXP + ["--input", f"{w}/s.npz", "--output", f"{w}/o.npy"])[-1],
     ["s.npz", "jaw"])


def bad_crc(w):
    npz(f"{w}/s.npz", **seq_arrays())
    data = bytearray(open(f"{w}/s.npz", "rb").read())
    i = data.find(b"exp.npy") + 7 + 200  # inside the member's data
    data[i] ^= 0xff
    open(f"{w}/s.npz", "wb").write(bytes(data))
    return EXP + ["--input", f"{w}/s.npz", "--output", f"{w}/o.npy"]


case("export", "member with a bad CRC-32", bad_crc, ["s.npz", "CRC-32"])


def huge(w):
    a = seq_arrays(frames=400_000)
    np.savez_compressed(f"{w}/big.npz", **a)
    return EXP + ["--input", f"{w}/big.npz", "--output", f"{w}/o.npy"]


case("export", "declares 400 000 frames", huge, ["big.npz", "more than the limit of 360000"])
RSS = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
       "print('peak_rss_mb=%d' % (resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss // 1024)"
       ", file=sys.stderr); sys.exit(r.returncode)")


def long_export(w):
    np.savez_compressed(f"{w}/long.npz", **seq_arrays(frames=6000))
    return EXP + ["--input", f"{w}/long.npz", "--output", f"{w}/long.npy"]


def long_export_check(w, out):
    rss = int(out.split("peak_rss_mb=")[1].split()[0])
    size = os.path.getsize(f"{w}/long.npy")
    assert size > 6000 * 5023 * 3 * 4, size
    os.remove(f"{w}/long.npy")
    # The same export of 20 frames: what LibTorch and the model take on their own.
    np.savez(f"{w}/short.npz", **seq_arrays(frames=20))
    _, base = run([sys.executable, "-c", RSS, ethead] + EXP +
                  ["--input", f"{w}/short.npz", "--output", f"{w}/short.npy"], cwd=w,
                  wrap=lambda cmd: cmd[1:])
    base = int(base.split("peak_rss_mb=")[1].split()[0])
    for f in ("short.npz", "short.npy"):
        os.remove(f"{w}/{f}")
    # The 6000 frames' vertices are 345 MiB; streamed, the process holds 64 frames of them.
    assert rss < base + 100, f"peak RSS {rss} MB against {base} MB for 20 frames"


case("export", "6000 frames stream (memory does not grow with the length)", long_export,
     ["wrote 6000 frames"], rc=0, check=long_export_check,
     fault=("wrap", lambda cmd: [sys.executable, "-c", RSS] + cmd))
case("export", "unknown format", lambda w: EXP + ["--input", SEQ, "--output", f"{w}/o",
                                                  "--format", "xyz"], ["unknown --format 'xyz'", "gltf or glb"])
case("export", "npy format without .npy", lambda w: EXP + ["--input", SEQ, "--output", f"{w}/o.obj",
                                                           "--format", "npy"],
     ["o.obj", "ending in .npy"])
case("export", "missing FLAME model",
     lambda w: ["export", "--flame", f"{w}/m.npz", "--input", SEQ, "--output", f"{w}/o.npy"],
     ["m.npz", "no such file"])
case("export", "FIFO as --input",
     lambda w: EXP + ["--input", mkfifo(f"{w}/s.npz"), "--output", f"{w}/o.npy"],
     ["s.npz", "FIFO"])
case("export", "--chunk 0", lambda w: EXP + ["--input", SEQ, "--output", f"{w}/o.npy", "--chunk",
                                             "0"], ["--chunk 0"])
case("export", "npy on a full disk", lambda w: EXP + ["--input", SEQ, "--output", f"{w}/d/o.npy"],
     ["o.npy", "failed"], fault=("full", "d"))
case("export", "obj folder on a full disk",
     lambda w: EXP + ["--input", SEQ, "--output", f"{w}/d/v", "--format", "obj"], ["v"],
     fault=("full", "d"))
case("export", "into a read-only folder",
     lambda w: EXP + ["--input", SEQ, "--output", f"{w}/d/v", "--format", "obj"],
     ["d/v", "not writable"], fault=("readonly", "d"))


# eval
def eval_args(w, gt=None, pred=None, out=None, extra=()):
    return (["eval", "--flame", FLAME, "--regions", REGIONS, "--gt", gt or f"{fx}/data",
             "--pred", pred or f"{fx}/data", "--output", out or f"{w}/r.json"] + list(extra))


case("eval", "--markdown is a folder (JSON written before)",
     lambda w: (os.makedirs(f"{w}/md"), eval_args(w, extra=["--markdown", f"{w}/md"]))[-1],
     ["md", "exists and is a folder"])
case("eval", "--output inside the ground-truth folder",
     lambda w: eval_args(w, out=SEQ), [os.path.basename(SEQ), "input"])
case("eval", "missing ground-truth folder", lambda w: eval_args(w, gt=f"{w}/none"),
     ["none", "does not exist"])
case("eval", "a prediction missing",
     lambda w: (os.makedirs(f"{w}/p"), shutil.copy(SEQ, f"{w}/p/"),
                eval_args(w, pred=f"{w}/p"))[-1], ["prediction"])
case("eval", "report into a read-only folder",
     lambda w: eval_args(w, out=f"{w}/d/r.json"), ["r.json", "not writable"],
     fault=("readonly", "d"))


def eval_loop(w):
    os.makedirs(f"{w}/p")
    for c in CLIPS:
        shutil.copy(c + ".npz", f"{w}/p/")
    os.symlink(".", f"{w}/p/again")
    os.makedirs(f"{w}/g")
    for c in CLIPS:
        shutil.copy(c + ".npz", f"{w}/g/")
    return eval_args(w, gt=f"{w}/g", pred=f"{w}/p",
                     extra=["--markdown", f"{w}/r.md", "--per-emotion"])


def eval_loop_check(w):
    r = json.load(open(f"{w}/r.json"))
    assert r["all"]["sequences"] == len(CLIPS), r["all"]
    assert r["all"]["fid_reliable"] is False, r["all"]
    assert "†" in open(f"{w}/r.md").read()


case("eval", "symlink loop in --pred, FID_k over 4 flagged", eval_loop, ["wrote"], rc=0,
     check=eval_loop_check)

# prep
PREP = ["prep", "3d", "--config", TINY, "--device", "cpu"]
case("prep", "cache into someone else's folder",
     lambda w: (user_folder(f"{w}/c"), PREP + ["--data", f"{fx}/data", "--output", f"{w}/c"])[-1],
     ["c'", "not written by ethead"])
case("prep", "cache is the data folder",
     lambda w: PREP + ["--data", f"{fx}/data", "--output", f"{fx}/data"], ["data", "is the input"])
case("prep", "cache inside the data folder",
     lambda w: PREP + ["--data", f"{fx}/data", "--output", f"{fx}/data/cache"],
     ["cache", "inside the input folder"])


def prep_corrupt(w):
    shutil.copytree(f"{fx}/data", f"{w}/data")
    last = sorted(os.path.join(d, f) for d, _, fs in os.walk(f"{w}/data") for f in fs
                  if f.endswith(".wav"))[-1]
    open(last, "wb").write(os.urandom(2000))
    return PREP + ["--data", f"{w}/data", "--output", f"{w}/cache"]


case("prep", "a corrupt clip: no partial cache", prep_corrupt, ["unsupported or unreadable"])


def prep_lonely(w):
    shutil.copytree(f"{fx}/data", f"{w}/data")
    shutil.copy(SEQ, f"{w}/data/lonely.npz")
    return PREP + ["--data", f"{w}/data", "--output", f"{w}/cache"]


case("prep", "a clip without its audio is reported", prep_lonely,
     ["lonely.npz", "no audio file"], rc=0,
     check=lambda w: os.path.isfile(f"{w}/cache/features.json"))

# train
TRAIN = ["train", "--config", TINY, "--data", f"{fx}/data"]
case("train", "steps = 2^63",
     lambda w: TRAIN + ["--output", f"{w}/run", "--set", "train.steps=9223372036854775808"],
     ["train.steps", "outside the integer range"])
case("train", "missing data folder",
     lambda w: ["train", "--config", TINY, "--data", f"{w}/none", "--output", f"{w}/run"],
     ["none", "does not exist"])
case("train", "deeply nested config",
     lambda w: (open(f"{w}/c.json", "w").write("[" * 100000),
                ["train", "--config", f"{w}/c.json", "--data", f"{fx}/data", "--output",
                 f"{w}/run"])[-1], ["c.json", "nest"])
case("train", "--threads 0", lambda w: TRAIN + ["--output", f"{w}/run", "--threads", "0"],
     ["--threads"])
case("train", "batch = 1e12", lambda w: TRAIN + ["--output", f"{w}/run", "--set",
                                                 "train.batch=1000000000000"],
     ["batch: must be in [1, 4096], got 1000000000000"])
case("train", "output folder is someone else's",
     lambda w: TRAIN + ["--output", user_folder(f"{w}/mine", ("notes.txt", "log.jsonl"))],
     ["mine", "not written by ethead"])


def oom_limit(w):
    def pre():
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
    return pre


# 2048 windows: the vertex loss alone needs 2048 x 32 x 5023 x 3 floats (3.9 GB), past the
# 3 GB address-space limit. The run folder (config.json, log.jsonl, no checkpoint) stays:
# a rerun with a smaller batch reuses it.
case("train", "out of memory names the run, the batch and the data",
     lambda w: TRAIN + ["--output", f"{w}/run", "--set", "train.batch=2048"],
     ["train step 1 of run", "train.batch = 2048", "data '", "out of memory", "lower the batch"],
     fault=("preexec", oom_limit), leaves=("run",))


def no_state(w):
    shutil.copytree(RUN, f"{w}/run")
    for d, _, fs in os.walk(f"{w}/run"):
        if "state.json" in fs:
            os.remove(os.path.join(d, "state.json"))
    return TRAIN + ["--output", f"{w}/run", "--resume"]


case("train", "resume without state.json (not 'a config file')", no_state,
     ["state.json", "JSON file"])


# train-latent (the MASE export it trains against is checked before the run folder is made)
LATENT = ["train-latent", "--config", os.path.join(src, "configs/latent_tiny.json"), "--data",
          f"{fx}/data"]
case("train-latent", "missing encoder folder",
     lambda w: LATENT + ["--encoder", f"{w}/none", "--output", f"{w}/run"],
     ["speech encoder folder", "none", "does not exist"])
case("train-latent", "encoder folder that is no MASE export",
     lambda w: (os.makedirs(f"{w}/enc"), open(f"{w}/enc/config.json", "w").write('{"width": 8}'),
                LATENT + ["--encoder", f"{w}/enc", "--output", f"{w}/run"])[-1],
     ["enc/config.json", "\"model\" object"])
case("train-latent", "batch 1 (no negatives)",
     lambda w: LATENT + ["--encoder", f"{w}/none", "--output", f"{w}/run", "--set",
                         "train.batch=1"], ["latent_tiny.json", "batch: must be in [2, 4096]"])


# view
case("view", "missing input", lambda w: ["view", f"{w}/none.npz", "--output", f"{w}/v.html"],
     ["none.npz", "no such file"])
case("view", "a WAV as input", lambda w: ["view", WAV, "--output", f"{w}/v.html"],
     [CLIP_NAME + ".wav", "neither a sequence .npz nor a .glb"])
case("view", "a sequence without --flame", lambda w: ["view", SEQ, "--output", f"{w}/v.html"],
     [CLIP_NAME + ".npz", "--flame model.npz is needed"])
case("view", "output that is not .html",
     lambda w: ["view", SEQ, "--flame", FLAME, "--output", f"{w}/v.glb"],
     ["--output", "must end in .html"])


# ablate
def ablate_table(w):
    os.makedirs(f"{w}/t")
    row = {"label": "base", "paper": "ab1.wo_both",
           "generator": {"config": os.path.join(src, "tests/common/tiny_run.json"), "set": []}}
    with open(f"{w}/t/base.json", "w") as f:
        json.dump(row, f)
    with open(f"{w}/t.json", "w") as f:
        json.dump({"table": "t", "caption": "test",
                   "rows": [{"section": "lower", "row": "t/base.json"}]}, f)
    return f"{w}/t.json"


ABLATE = ["ablate", "--data", f"{fx}/data", "--val", f"{fx}/data", "--test", f"{fx}/data"]
case("ablate", "unknown table",
     lambda w: ABLATE + ["--table", "ab2", "--tables", os.path.join(src, "configs/ablations"),
                         "--output", f"{w}/a"], ["--table 'ab2'", "no table file"])
case("ablate", "--seeds 0", lambda w: ABLATE + ["--table", ablate_table(w), "--seeds", "0",
                                                "--output", f"{w}/a"], ["--seeds 0"])
case("ablate", "MASE rows without --av",
     lambda w: ABLATE + ["--table", "ab1", "--tables", os.path.join(src, "configs/ablations"),
                         "--tiny", "--output", f"{w}/a"], ["--av", "prep av"])
case("ablate", "a row naming a missing config",
     lambda w: (ablate_table(w), open(f"{w}/t/base.json", "w").write(json.dumps(
         {"label": "base", "generator": {"config": "nothing.json"}})),
                ABLATE + ["--table", f"{w}/t.json", "--output", f"{w}/a"])[-1],
     ["base.json", "generator.config", "nothing.json"])
case("ablate", "output folder is someone else's",
     lambda w: ABLATE + ["--table", ablate_table(w), "--output",
                         user_folder(f"{w}/mine", ("table.md",))], ["mine", "not written by ethead"])
case("ablate", "unknown --set stage",
     lambda w: ABLATE + ["--table", ablate_table(w), "--set", "train.steps=3", "--output",
                         f"{w}/a"], ["generator."])


# infer
def infer_args(w, inp=None, out=None, extra=()):
    return (["infer", "--checkpoint", RUN, "--input", inp or WAV, "--output", out or f"{w}/out"]
            + FAST + list(extra))


def gt_beside(w):
    shutil.copy(WAV, f"{w}/a.wav")
    shutil.copy(SEQ, f"{w}/a.npz")
    return infer_args(w, inp=w, out=w)


case("infer", "output is the input folder (ground truth overwritten before)", gt_beside,
     ["is the input"])
case("infer", "output into someone else's folder",
     lambda w: (user_folder(f"{w}/o"), infer_args(w, out=f"{w}/o"))[-1],
     ["o'", "not written by ethead"])


def mesh_user(w):
    user_folder(f"{w}/o", (".ethead-output",))
    user_folder(f"{w}/o/{CLIP_NAME}")
    return infer_args(w, out=f"{w}/o", extra=["--meshes", "obj"])


case("infer", "--meshes over someone else's <clip>/ folder", mesh_user,
     [CLIP_NAME, "not written by ethead"])


def nan_shape(w):
    shutil.copy(WAV, f"{w}/a.wav")
    npz(f"{w}/a.npz", **seq_arrays(shape=np.full(100, np.nan, np.float32)))
    return infer_args(w, inp=f"{w}/a.wav")


case("infer", "NaN in the shape beside the audio", nan_shape, ["a.npz", "shape", "NaN"])


def nan_weight(w):
    shutil.copytree(RUN, f"{w}/run")
    st = [os.path.join(d, f) for d, _, fs in os.walk(f"{w}/run") for f in fs
          if f == "model.safetensors"][0]
    data = bytearray(open(st, "rb").read())
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + n])
    name, meta = next((k, v) for k, v in header.items() if k != "__metadata__"
                      and v["dtype"] == "F32")
    off = 8 + n + meta["data_offsets"][0]
    data[off:off + 4] = struct.pack("<f", float("nan"))
    open(st, "wb").write(bytes(data))
    return ["infer", "--checkpoint", f"{w}/run", "--input", WAV, "--output", f"{w}/out"] + FAST


case("infer", "NaN in a checkpoint weight", nan_weight, ["model.safetensors", "NaN"])
case("infer", "--border-blend 1000", lambda w: infer_args(w, extra=["--border-blend", "1000"]),
     ["border_blend", "1000", "window"])
case("infer", "FIFO as --input", lambda w: infer_args(w, inp=mkfifo(f"{w}/p.wav")),
     ["p.wav", "FIFO"])
case("infer", "missing checkpoint",
     lambda w: ["infer", "--checkpoint", f"{w}/none", "--input", WAV, "--output", f"{w}/o"],
     ["none", "does not exist"])
case("infer", "--batch 0", lambda w: infer_args(w, extra=["--batch", "0"]), ["batch", "got 0"])
case("infer", "--steps -1", lambda w: infer_args(w, extra=["--steps", "-1"]),
     ["sampling_steps", "-1"])
case("infer", "output into a read-only folder", lambda w: infer_args(w, out=f"{w}/d/o"),
     ["d/o", "not writable"], fault=("readonly", "d"))
case("infer", "output on a full disk", lambda w: infer_args(w, out=f"{w}/d/o"), ["failed"],
     fault=("full", "d"))

# bench
BENCH = ["bench", "--config", TINY, "--device", "cpu", "--ddpm-steps", "1"]
case("bench", "--seconds -5", lambda w: BENCH + ["--seconds", "-5"], ["--seconds -5"])
case("bench", "--seconds nan", lambda w: BENCH + ["--seconds", "nan"], ["--seconds nan"])
case("bench", "--seconds 1e9", lambda w: BENCH + ["--seconds", "1e9"], ["--seconds 1e+09"])
case("bench", "--utterances 0", lambda w: BENCH + ["--utterances", "0"], ["--utterances 0"])

# synth
if has["synth"]:
    case("synth", "into someone else's folder",
         lambda w: (user_folder(f"{w}/c"), ["synth", "--output", f"{w}/c", "--speakers", "1"])[-1],
         ["c'", "not written by ethead"])
    case("synth", "--speakers 0", lambda w: ["synth", "--output", f"{w}/c", "--speakers", "0"],
         ["speakers"])
    case("synth", "output is a file",
         lambda w: (open(f"{w}/c", "w").write("x"), ["synth", "--output", f"{w}/c"])[-1],
         ["exists and is a file"])

# render
if has["render"]:
    R = ["render", "--flame", FLAME, "--input", SEQ]
    for size in ("0", "1", "-5", "8192"):
        case("render", f"--size {size}", lambda w, s=size: R + ["--size", s, "--output",
                                                                f"{w}/v.mp4"],
             [f"--size {size} pixels is outside [16, 4096]"])
    case("render", "--output is a folder (failed after rendering before)",
         lambda w: (os.makedirs(f"{w}/v.mp4"), R + ["--size", "32", "--output", f"{w}/v.mp4"])[-1],
         ["v.mp4", "exists and is a folder"])
    case("render", "--still-frame 9999 (failed after writing the video before)",
         lambda w: R + ["--size", "32", "--output", f"{w}/v.mp4", "--still", f"{w}/s.png",
                        "--still-frame", "9999"], ["--still-frame 9999", "beyond the last frame"])
    case("render", "missing --audio", lambda w: R + ["--size", "32", "--output", f"{w}/v.mp4",
                                                     "--audio", f"{w}/none.wav"],
         ["none.wav", "no such file"])
    case("render", "unknown view", lambda w: R + ["--view", "top", "--output", f"{w}/v.mp4"],
         ["top"])
    case("render", "into a read-only folder", lambda w: R + ["--size", "32", "--output",
                                                             f"{w}/d/v.mp4"],
         ["v.mp4", "not writable"], fault=("readonly", "d"))
    case("render", "on a full disk (mp4 without moov before)",
         lambda w: R + ["--size", "64", "--output", f"{w}/d/v.mp4"], ["v.mp4"],
         fault=("full", "d"))

# --- run -----------------------------------------------------------------------------------
os.makedirs(os.path.join(root, "w"))
listings = tempfile.mkdtemp(prefix="ethead-bad-listings-")  # outside the snapshotted tree
pristine = os.path.join(listings, "fx")  # to restore the fixtures after a case damaged them
shutil.copytree(fx, pristine, symlinks=True)
failures = []
for c in cases:
    label = f"{c['command']}: {c['name']}"
    if only and only not in label:
        continue
    w = work(c)
    wrap = preexec = None
    listing = None
    if c["fault"] and c["fault"][0] == "wrap":
        wrap = c["fault"][1]
    elif c["fault"] and c["fault"][0] == "preexec":
        preexec = c["fault"][1](w)
    elif c["fault"]:
        kind, sub = c["fault"]
        mount = os.path.join(w, sub)
        os.makedirs(mount)
        if NAMESPACE:
            listing = os.path.join(listings, f"listing-{len(results)}")
            wrap = tmpfs_wrap(mount, listing, readonly=(kind == "readonly"))
        elif kind == "full":
            preexec = fsize_limit(32 * 1024)
        elif not ROOT_USER:
            os.chmod(mount, 0o555)
        else:
            results.append((label, "skipped (root, no mount namespace)"))
            continue
    args = c["args"](w)
    before = snapshot()
    t0 = time.time()
    rc, out = run(args, cwd=w, wrap=wrap, preexec=preexec)
    dt = time.time() - t0
    problems = []
    if rc != c["rc"]:
        problems.append(f"exit code {rc}, expected {c['rc']}")
    for e in c["expect"]:
        if e not in out:
            problems.append(f"message lacks {e!r}")
    if c["rc"] != 0:
        if "Traceback" in out or "terminate called" in out or "Exception raised from" in out:
            problems.append("a raw exception or stack trace")
        changes = diff(before, snapshot())
        allowed = [os.path.relpath(os.path.join(w, p), root) for p in c["leaves"]]
        changes = [x for x in changes if not (x.startswith("created ") and any(
            x[8:] == a or x[8:].startswith(a + os.sep) for a in allowed))]
        if changes:
            problems.append("tree changed: " + ", ".join(changes[:8]))
            if any(x.split(" ", 1)[1].startswith("fx") for x in changes):
                shutil.rmtree(fx)
                shutil.copytree(pristine, fx, symlinks=True)
        if listing and not os.path.exists(listing):
            problems.append("the faulty disk was not listed (killed?)")
        elif listing:
            left = [l for l in open(listing).read().split() if l not in (".", "./fill")]
            if left:
                problems.append("left on the faulty disk: " + ", ".join(left))
    elif c["check"]:
        try:
            if c["check"].__code__.co_argcount == 2:
                c["check"](w, out)
            else:
                c["check"](w)
        except Exception as e:  # noqa: BLE001 - an assertion, or a missing output
            problems.append(f"check failed: {type(e).__name__}: {e}")
    known = bool(problems) and c["known"]
    if known:
        problems.append("known: " + c["known"])
    status = "ok" if not problems else ("KNOWN: " if known else "FAIL: ") + "; ".join(problems)
    results.append((label, status))
    print(f"{'ok  ' if not problems else ('KNOWN' if known else 'FAIL')} {dt:5.1f}s  {label}"
          + ("" if not problems else "\n       " + "; ".join(problems)
             + "\n       output: " + out.strip().replace("\n", "\n               ")[-600:]),
          flush=True)
    if problems and not known:
        failures.append(label)

ran = [r for r in results if not r[1].startswith("skipped")]
commands = sorted({c["command"] for c in cases})
print(f"bad_inputs: {len(ran)} cases over {len(commands)} commands ({', '.join(commands)}), "
      f"{len(results) - len(ran)} skipped, {len(failures)} failed, "
      f"{sum(r[1].startswith('KNOWN') for r in results)} known, faults by {FAULTS}, "
      f"{time.time() - started:.0f} s")
if not keep:
    shutil.rmtree(root, ignore_errors=True)
    shutil.rmtree(listings, ignore_errors=True)
else:
    print("kept", root)
if failures:
    sys.exit(1)
print("bad_inputs: ok")
