#!/usr/bin/env python3
"""Tests scripts/convert_weights.py on checkpoints written the way the published ones are.

WavLM: HF's pytorch_model.bin is a state dict saved by torch.save, next to config.json (here
with the torch>=2.1 parametrizations names, a `wavlm.` prefix and pre-training leftovers).
emotion2vec: the official model.pt is a dict with the weights under `model` and a config entry
(`cfg`, fairseq style), shipped beside config.yaml (model_conf).

  convert_weights_test.py                      run the checks (ctest)
  convert_weights_test.py --make-originals DIR write DIR/wavlm/{pytorch_model.bin,config.json}
                                               and DIR/e2v/model.pt for the C++ test
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

import torch

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = os.path.join(HERE, "..", "..", "scripts")
FIX = os.path.join(HERE, "fixtures")
sys.path.insert(0, SCRIPTS)
import convert_weights as cw  # noqa: E402

import yaml  # noqa: E402  (python3-yaml)


def wavlm_original(d):
    """The group-norm fixture as HF ships it: a torch.save'd state dict + config.json."""
    os.makedirs(d, exist_ok=True)
    sd = cw.load_safetensors(os.path.join(FIX, "wavlm_group_postln.safetensors"))
    sd = {"wavlm." + k: v for k, v in sd.items()}  # as a task model (WavLMForCTC) stores it
    sd["wavlm.masked_spec_embed"] = torch.zeros(32)
    sd["lm_head.weight"] = torch.zeros(5, 32)
    torch.save(sd, os.path.join(d, "pytorch_model.bin"))
    shutil.copy(os.path.join(FIX, "wavlm_group_postln.json"), os.path.join(d, "config.json"))
    return sd


def e2v_original(d, with_cfg=True):
    """The emotion2vec fixture as the official checkpoint: {'model': state dict, 'cfg': ...}."""
    os.makedirs(d, exist_ok=True)
    sd = cw.load_safetensors(os.path.join(FIX, "emotion2vec_tiny.safetensors"))
    sd["modality_encoders.AUDIO.decoder.proj.weight"] = torch.zeros(48, 16)
    sd["_ema"] = torch.zeros(1)
    with open(os.path.join(FIX, "emotion2vec_tiny.yaml")) as f:
        conf = cw._numbers(yaml.safe_load(f))["model_conf"]
    ckpt = {"model": sd, "cfg": {"model": conf, "task": {"sample_rate": 16000}} if with_cfg else None}
    torch.save(ckpt, os.path.join(d, "model.pt"))
    return sd, conf


def run(*args):
    p = subprocess.run([sys.executable, os.path.join(SCRIPTS, "convert_weights.py"), *args],
                       capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


def check(cond, msg):
    if not cond:
        raise AssertionError(msg)


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--make-originals":
        wavlm_original(os.path.join(sys.argv[2], "wavlm"))
        e2v_original(os.path.join(sys.argv[2], "e2v"))
        return 0
    tmp = tempfile.mkdtemp()
    try:
        # WavLM: prefix stripped, leftovers dropped, parametrized weight norm renamed.
        sd = wavlm_original(os.path.join(tmp, "wavlm"))
        rc, out = run("--model", "wavlm", os.path.join(tmp, "wavlm"), os.path.join(tmp, "w_out"))
        check(rc == 0, out)
        got = cw.load_safetensors(os.path.join(tmp, "w_out", "model.safetensors"))
        check("encoder.pos_conv_embed.conv.weight_g" in got, sorted(got)[:5])
        check(torch.equal(got["encoder.pos_conv_embed.conv.weight_v"],
                          sd["wavlm.encoder.pos_conv_embed.conv.parametrizations.weight.original1"]),
              "weight_v differs")
        check(not any(k.startswith(("wavlm.", "lm_head")) or k == "masked_spec_embed" for k in got),
              "leftovers kept")
        check(len(got) == len(sd) - 2, f"{len(got)} tensors of {len(sd)}")
        cfg = json.load(open(os.path.join(tmp, "w_out", "config.json")))
        check(cfg["model_type"] == "wavlm", cfg)

        # emotion2vec: config from the checkpoint's cfg, then from --config config.yaml.
        sd, conf = e2v_original(os.path.join(tmp, "e2v"))
        rc, out = run("--model", "emotion2vec", os.path.join(tmp, "e2v", "model.pt"),
                      os.path.join(tmp, "e_out", "x.safetensors"))
        check(rc == 0, out)
        got = cw.load_safetensors(os.path.join(tmp, "e_out", "x.safetensors"))
        check(len(got) == len(sd) - 2 and all(torch.equal(got[k], sd[k]) for k in got), "e2v tensors")
        cfg = json.load(open(os.path.join(tmp, "e_out", "config.json")))
        check(cfg["model_type"] == "emotion2vec" and cfg["embed_dim"] == 48
              and cfg["norm_eps"] == 1e-5, cfg)
        e2v_original(os.path.join(tmp, "e2v_nocfg"), with_cfg=False)
        rc, out = run("--model", "emotion2vec", os.path.join(tmp, "e2v_nocfg", "model.pt"),
                      os.path.join(tmp, "e_out2"))
        check(rc == 1 and "pass --config" in out, out)
        rc, out = run("--model", "emotion2vec", "--config", os.path.join(FIX, "emotion2vec_tiny.yaml"),
                      os.path.join(tmp, "e2v_nocfg", "model.pt"), os.path.join(tmp, "e_out2"))
        check(rc == 0, out)

        # Every problem listed: a missing key, an unexpected one and a wrong shape.
        bad = dict(sd)
        del bad["blocks.1.mlp.fc1.bias"]
        bad["blocks.0.attn.proj.weight"] = torch.zeros(3, 3)
        bad["blocks.0.surprise"] = torch.zeros(2)
        torch.save({"model": bad, "cfg": {"model": conf}}, os.path.join(tmp, "bad.pt"))
        rc, out = run("--model", "emotion2vec", os.path.join(tmp, "bad.pt"), os.path.join(tmp, "b"))
        check(rc == 1, out)
        for s in ("1 missing key(s): blocks.1.mlp.fc1.bias", "1 unexpected key(s): blocks.0.surprise",
                  "blocks.0.attn.proj.weight: checkpoint (3, 3), expected (48, 48)"):
            check(s in out, f"'{s}' not in: {out}")

        # Wrong model, truncated file.
        rc, out = run("--model", "wavlm", "--config", os.path.join(FIX, "wavlm_group_postln.json"),
                      os.path.join(tmp, "e2v", "model.pt"), os.path.join(tmp, "c"))
        check(rc == 1 and "emotion2vec checkpoint, not WavLM" in out, out)
        raw = open(os.path.join(tmp, "e2v", "model.pt"), "rb").read()
        open(os.path.join(tmp, "trunc.pt"), "wb").write(raw[: len(raw) // 2])
        rc, out = run("--model", "emotion2vec", os.path.join(tmp, "trunc.pt"), os.path.join(tmp, "d"))
        check(rc == 1 and "cannot read" in out and "trunc.pt" in out, out)
        print("convert_weights: all checks passed")
        return 0
    finally:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    sys.exit(main())
