"""What a tiny `ethead train` run records beside its checkpoints.

TensorBoard: its event files read back with a reader written from the format's
specification (tests/io/tfevents_reader.py): every number of every log.jsonl
record is a scalar "<type>/<key>" at its step (float32), and nothing else;
after a resume from an earlier checkpoint the scalars past it are the resumed
run's, once each (TensorBoard's orphan purge at the session start the resume
writes).

Provenance: `ethead info --checkpoint --json` shows the commit of the source
tree (git, read here), the SHA-256 of config.json and of the data's manifest
(both computed here with hashlib from the documented rule), the device; the
run's provenance.json lists both starts; a checkpoint whose model file says it
was written by a newer format is refused, naming the file.

usage: run_records_test.py <ethead> <source dir>
"""
import hashlib
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile

ethead, src = sys.argv[1], sys.argv[2]
sys.path.insert(0, os.path.join(src, "tests", "io"))
import tfevents_reader  # noqa: E402

tmp = tempfile.mkdtemp(prefix="ethead-tb-")
run = os.path.join(tmp, "run")


def sh(*args):
    r = subprocess.run(args, capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(args)}\n{r.stdout}\n{r.stderr}"


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def expected():
    want = {}

    def leaves(tag, v, step):
        if isinstance(v, dict):
            for k, x in v.items():
                leaves(f"{tag}/{k}", x, step)
        elif isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            want.setdefault(tag, []).append((step, f32(v)))

    for line in open(os.path.join(run, "log.jsonl")):
        r = json.loads(line)
        for k, v in r.items():
            if k not in ("step", "type"):
                leaves(f"{r.get('type', 'log')}/{k}", v, r["step"])
    return want


def check(label):
    got = {t: [(s, v) for s, v in xs] for t, xs in tfevents_reader.read_folder(run).items() if xs}
    want = expected()
    assert sorted(got) == sorted(want), f"{label}: tags {sorted(got)} != {sorted(want)}"
    for tag in want:
        assert got[tag] == want[tag], f"{label}: {tag}: {got[tag]} != {want[tag]}"
    return sum(len(v) for v in want.values()), len(want)


try:
    sh(sys.executable, os.path.join(src, "tests/train/make_clips.py"), os.path.join(tmp, "data"),
       "4", "3", "1.2", "2.0")
    common = [ethead, "train", "--quiet", "--config",
              os.path.join(src, "tests/common/tiny_run.json"), "--data",
              os.path.join(tmp, "data"), "--val", os.path.join(tmp, "data"), "--output", run,
              "--set", "train.log_every=1", "--set", "train.checkpoint_every=3",
              "--set", "train.validate_every=3", "--set", "train.device=cpu",
              "--set", "train.keep_checkpoints=5"]
    sh(*common, "--set", "train.steps=6")
    n, tags = check("fresh run")
    assert tags >= 5 and any(t.startswith("val/") for t in expected()), sorted(expected())
    # As after a kill between the checkpoints: the run goes on from step 3.
    shutil.rmtree(os.path.join(run, "checkpoints", "step_00000006"))
    sh(*common, "--resume", "--set", "train.steps=6")
    files = [f for f in os.listdir(run) if f.startswith("events.out.tfevents.")]
    assert len(files) >= 1, files
    n2, _ = check("resumed run")  # (a resumed run logs its baselines again)
    assert n2 >= n, (n, n2)

    # Provenance.
    r = subprocess.run([ethead, "info", "--checkpoint", run, "--json"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    p = info["provenance"]
    assert info["step"] == 6 and p["step"] == 6, info
    assert p["command"] == "train" and p["device"] == "cpu" and p["world_size"] == 1, p
    head = subprocess.run(["git", "-C", src, "rev-parse", "--short=12", "HEAD"],
                          capture_output=True, text=True)
    if head.returncode == 0:
        assert p["ethead"]["commit"].split("-")[0] == head.stdout.strip(), (p, head.stdout)
    config = open(os.path.join(run, "config.json"), "rb").read()
    assert p["config_sha256"] == hashlib.sha256(config).hexdigest(), p
    data = os.path.join(tmp, "data")
    lines = []
    for root, _, names in os.walk(data, followlinks=True):
        for f in names:
            full = os.path.join(root, f)
            if os.path.isfile(full):
                lines.append((os.path.relpath(full, data), os.path.getsize(full)))
    manifest = "".join(f"{n}\t{s}\n" for n, s in sorted(lines))
    d = p["inputs"]["data"]
    assert d["files"] == len(lines) and d["bytes"] == sum(s for _, s in lines), d
    assert d["manifest_sha256"] == hashlib.sha256(manifest.encode()).hexdigest(), d
    assert set(info["format_version"].values()) == {"1"}, info["format_version"]
    starts = json.load(open(os.path.join(run, "provenance.json")))["starts"]
    assert len(starts) == 2 and all(s["command"] == "train" for s in starts), starts
    text = subprocess.run([ethead, "info", "--checkpoint", run], capture_output=True, text=True)
    assert text.returncode == 0 and "manifest sha256 " + d["manifest_sha256"] in text.stdout, text

    # A checkpoint of a newer format is refused by name.
    newer = os.path.join(tmp, "newer")
    shutil.copytree(os.path.join(run, "checkpoints", "step_00000006"), newer)
    model = os.path.join(newer, "model.safetensors")
    blob = open(model, "rb").read()
    (n_header,) = struct.unpack("<Q", blob[:8])
    header = json.loads(blob[8:8 + n_header])
    header["__metadata__"]["ethead.format_version"] = "99"
    h = json.dumps(header).encode()
    h += b" " * (-len(h) % 8)
    open(model, "wb").write(struct.pack("<Q", len(h)) + h + blob[8 + n_header:])
    r = subprocess.run([ethead, "info", "--checkpoint", newer], capture_output=True, text=True)
    assert r.returncode != 0 and "model.safetensors" in r.stderr and "newer ethead" in r.stderr, r
    print(f"run_records_test: ok ({n} scalars under {tags} tags, {len(files)} event files; "
          f"provenance of {d['files']} data files)")
finally:
    shutil.rmtree(tmp, ignore_errors=True)
