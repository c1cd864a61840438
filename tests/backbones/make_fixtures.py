#!/usr/bin/env python3
"""Writes the parity fixtures of tests/backbones from the reference implementations.

References (never our own code):
  * WavLM: HF transformers' WavLMModel (needs `transformers`; it is on the GPU machine).
  * emotion2vec: the official FunASR model code (funasr/models/emotion2vec/*.py, fetched from
    modelscope/FunASR and run unmodified; --funasr names a folder holding that `funasr` package
    copy). Framework-only imports it makes (funasr.register, funasr.utils.load_utils, omegaconf,
    distutils) are stubbed by this script when they are absent; the model code itself is theirs.

Weights are random but deterministic: every tensor of the reference's state dict (sorted by
name) is drawn from one numpy RandomState with a scale chosen from its name and shape
(fill_random), so the same weights can be regenerated anywhere from the key list alone
(--regen, for the full-size checks whose weights are too big to keep).

  make_fixtures.py --out DIR [--funasr DIR] [--tiny] [--full] [--bench]

--tiny: the committed fixtures: <name>.safetensors + <name>.json|.yaml + <name>.npz (audio,
  expected hidden states). --full: base-plus / large / emotion2vec-base outputs with random
  weights (<name>_expected.npz, <name>_keys.json). --bench: Python reference speed, 10 s audio.
"""
import argparse
import json
import math
import os
import sys
import tarfile
import time
import types

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
for p in (HERE, os.path.join(HERE, "..", "..", "scripts")):
    if os.path.exists(os.path.join(p, "convert_weights.py")):
        sys.path.insert(0, p)
        break
from convert_weights import save_safetensors  # noqa: E402

torch.backends.cuda.matmul.allow_tf32 = False
torch.backends.cudnn.allow_tf32 = False


# ------------------------------------------------------------------------ weights and audio

def scale_for(name, shape):
    """Standard deviation of a random tensor: keeps activations O(1) through deep stacks."""
    if len(shape) >= 2:
        fan_in = int(np.prod(shape[1:])) if shape[0] > 1 else int(np.prod(shape))
        if name.endswith(("weight_g", "original0")):
            return None  # magnitude of weight norm: positive, see fill_random
        return 1.0 / math.sqrt(max(fan_in, 1))
    return 0.1


def fill_random(keys_shapes, seed):
    """[(name, shape)] sorted by name -> {name: float32 tensor}, reproducible from the list."""
    rs = np.random.RandomState(seed)
    out = {}
    for name, shape in sorted(keys_shapes):
        shape = tuple(shape)
        z = rs.standard_normal(size=shape).astype(np.float32)
        s = scale_for(name, shape)
        if s is None:
            v = 1.0 + 0.5 * np.abs(z)
        elif len(shape) == 1 and name.endswith("weight") and "norm" in name:
            v = 1.0 + s * z  # norm gains around 1
        else:
            v = s * z
        out[name] = torch.from_numpy(np.ascontiguousarray(v, dtype=np.float32))
    return out


def make_audio(batch, samples, seed):
    rs = np.random.RandomState(seed)
    t = np.arange(samples) / 16000.0
    rows = []
    for b in range(batch):
        f0 = 110 + 40 * b
        x = 0.3 * np.sin(2 * np.pi * f0 * t * (1 + 0.2 * np.sin(2 * np.pi * 3 * t)))
        x += 0.05 * rs.standard_normal(samples)
        rows.append(x * (0.5 + 0.5 * np.abs(np.sin(2 * np.pi * 1.5 * t))))
    return np.stack(rows).astype(np.float32)


def load_random(model, seed):
    sd = model.state_dict()
    filled = fill_random([(k, tuple(v.shape)) for k, v in sd.items()], seed)
    model.load_state_dict(filled, strict=True)
    return filled


# ------------------------------------------------------------------------------- WavLM

def wavlm_config(kind, **over):
    from transformers import WavLMConfig
    base = dict(hidden_dropout=0.0, attention_dropout=0.0, activation_dropout=0.0,
                feat_proj_dropout=0.0, layerdrop=0.0, mask_time_prob=0.0, mask_feature_prob=0.0,
                apply_spec_augment=False)
    if kind == "base-plus":
        base.update(feat_extract_norm="group", do_stable_layer_norm=False, conv_bias=False,
                    hidden_size=768, num_hidden_layers=12, num_attention_heads=12,
                    intermediate_size=3072)
    elif kind == "large":
        base.update(feat_extract_norm="layer", do_stable_layer_norm=True, conv_bias=True,
                    hidden_size=1024, num_hidden_layers=24, num_attention_heads=16,
                    intermediate_size=4096)
    base.update(over)
    return WavLMConfig(**base)


def run_wavlm(cfg, seed, audio):
    from transformers import WavLMModel
    model = WavLMModel(cfg).eval()
    weights = load_random(model, seed)
    with torch.no_grad():
        out = model(torch.from_numpy(audio), output_hidden_states=True)
    hs = torch.stack(out.hidden_states).numpy()
    return model, weights, {"hidden_states": hs, "extract_features": out.extract_features.numpy(),
                            "last_hidden_state": out.last_hidden_state.numpy()}


def tiny_wavlm_cases():
    common = dict(conv_dim=[32] * 7, hidden_size=32, num_hidden_layers=3, num_attention_heads=4,
                  intermediate_size=64, num_conv_pos_embedding_groups=4, num_buckets=16,
                  max_bucket_distance=20)
    return [
        ("wavlm_group_postln", dict(common, feat_extract_norm="group", do_stable_layer_norm=False,
                                    conv_bias=False, num_conv_pos_embeddings=16), False),
        # layer-norm extractor + pre-LN encoder (the large layout), odd positional kernel,
        # conv biases, and the classic weight_g/weight_v names.
        ("wavlm_layer_preln", dict(common, feat_extract_norm="layer", do_stable_layer_norm=True,
                                   conv_bias=True, num_conv_pos_embeddings=15), True),
    ]


# --------------------------------------------------------------------------- emotion2vec

E2V_BASE_CONF = {
    "loss_beta": 0.0, "loss_scale": None, "depth": 8, "start_drop_path_rate": 0.0,
    "end_drop_path_rate": 0.0, "num_heads": 12, "norm_eps": 1e-05, "norm_affine": True,
    "encoder_dropout": 0.1, "post_mlp_drop": 0.1, "attention_dropout": 0.1,
    "activation_dropout": 0.0, "dropout_input": 0.0, "layerdrop": 0.05, "embed_dim": 768,
    "mlp_ratio": 4.0, "layer_norm_first": False, "average_top_k_layers": 8,
    "end_of_block_targets": False, "clone_batch": 8, "layer_norm_target_layer": False,
    "batch_norm_target_layer": False, "instance_norm_target_layer": True,
    "instance_norm_targets": False, "layer_norm_targets": False, "ema_decay": 0.999,
    "ema_same_dtype": True, "log_norms": True, "ema_end_decay": 0.99999,
    "ema_anneal_end_step": 20000, "ema_encoder_only": False, "max_update": 100000,
    "extractor_mode": "layer_norm", "shared_decoder": None, "min_target_var": 0.1,
    "min_pred_var": 0.01, "supported_modality": "AUDIO", "mae_init": False, "seed": 1,
    "skip_ema": False, "cls_loss": 1.0, "recon_loss": 0.0, "d2v_loss": 1.0,
    "decoder_group": False, "adversarial_training": False, "adversarial_hidden_dim": 128,
    "adversarial_weight": 0.1, "cls_type": "chunk", "normalize": True,
    "modalities": {"audio": {
        "type": "AUDIO", "prenet_depth": 4, "prenet_layerdrop": 0.05, "prenet_dropout": 0.1,
        "start_drop_path_rate": 0.0, "end_drop_path_rate": 0.0, "num_extra_tokens": 10,
        "init_extra_token_zero": True, "mask_noise_std": 0.01, "mask_prob_min": None,
        "mask_prob": 0.5, "inverse_mask": False, "mask_prob_adjust": 0.05,
        "keep_masked_pct": 0.0, "mask_length": 5, "add_masks": False, "remove_masks": False,
        "mask_dropout": 0.0, "encoder_zero_mask": True, "mask_channel_prob": 0.0,
        "mask_channel_length": 64, "ema_local_encoder": False, "local_grad_mult": 1.0,
        "use_alibi_encoder": True, "alibi_scale": 1.0, "learned_alibi": False,
        "alibi_max_pos": None, "learned_alibi_scale": True, "learned_alibi_scale_per_head": True,
        "learned_alibi_scale_per_layer": False, "num_alibi_heads": 12, "model_depth": 8,
        "decoder": {"decoder_dim": 384, "decoder_groups": 16, "decoder_kernel": 7,
                    "decoder_layers": 4, "input_dropout": 0.1, "add_positions_masked": False,
                    "add_positions_all": False, "decoder_residual": True,
                    "projection_layers": 1, "projection_ratio": 2.0},
        "extractor_mode": "layer_norm",
        "feature_encoder_spec": "[(512, 10, 5)] + [(512, 3, 2)] * 4 + [(512,2,2)] + [(512,2,2)]",
        "conv_pos_width": 95, "conv_pos_groups": 16, "conv_pos_depth": 5,
        "conv_pos_pre_ln": False}},
}


def tiny_e2v_conf():
    conf = json.loads(json.dumps(E2V_BASE_CONF))
    conf.update(depth=3, embed_dim=48, num_heads=12)
    a = conf["modalities"]["audio"]
    a.update(prenet_depth=2, model_depth=3, conv_pos_width=35, conv_pos_groups=4,
             feature_encoder_spec="[(32, 10, 5)] + [(32, 3, 2)] * 4 + [(32,2,2)] + [(32,2,2)]")
    a["decoder"].update(decoder_dim=16, decoder_groups=4, decoder_layers=2)
    return conf


def install_funasr(funasr_dir):
    """Makes `funasr.models.emotion2vec` importable from a copy of those files."""
    sys.path.insert(0, funasr_dir)
    for name in ("funasr", "funasr.models", "funasr.utils"):
        if name not in sys.modules:
            m = types.ModuleType(name)
            m.__path__ = [os.path.join(funasr_dir, *name.split("."))]
            sys.modules[name] = m
    reg = types.ModuleType("funasr.register")

    class _Tables:
        def register(self, *a, **k):
            return lambda cls: cls
    reg.tables = _Tables()
    sys.modules["funasr.register"] = reg
    lu = types.ModuleType("funasr.utils.load_utils")
    lu.load_audio_text_image_video = None
    sys.modules["funasr.utils.load_utils"] = lu
    try:
        import omegaconf  # noqa: F401
    except ImportError:
        om = types.ModuleType("omegaconf")

        class _Cfg(dict):
            def __getattr__(self, k):
                try:
                    v = self[k]
                except KeyError:
                    raise AttributeError(k)
                return _Cfg(v) if isinstance(v, dict) else v

            def get(self, k, d=None):
                v = dict.get(self, k, d)
                return _Cfg(v) if isinstance(v, dict) else v

        om.OmegaConf = types.SimpleNamespace(create=lambda d: _Cfg(d))
        om.MISSING = "???"
        om.II = lambda s: s
        sys.modules["omegaconf"] = om
    try:
        from distutils.version import LooseVersion  # noqa: F401
    except ImportError:
        du = types.ModuleType("distutils")
        duv = types.ModuleType("distutils.version")

        class LooseVersion:
            def __init__(self, v):
                self.v = tuple(int(x) for x in v.split("+")[0].split(".")[:2] if x.isdigit())

            def __ge__(self, o):
                return self.v >= o.v
        duv.LooseVersion = LooseVersion
        du.version = duv
        sys.modules["distutils"] = du
        sys.modules["distutils.version"] = duv
    sys.modules["funasr.models.emotion2vec"] = types.ModuleType("funasr.models.emotion2vec")
    sys.modules["funasr.models.emotion2vec"].__path__ = [
        os.path.join(funasr_dir, "funasr", "models", "emotion2vec")]
    from funasr.models.emotion2vec.model import Emotion2vec
    return Emotion2vec


def run_e2v(Emotion2vec, conf, seed, audio, drop_decoder=False):
    conf = json.loads(json.dumps(conf))
    if drop_decoder:
        conf["modalities"]["audio"]["decoder"] = None
    model = Emotion2vec(model_conf=conf).eval()
    weights = load_random(model, seed)
    enc = model.modality_encoders["AUDIO"]
    captured = {}
    hooks = [enc.context_encoder.register_forward_hook(
        lambda m, i, o: captured.__setitem__("ctx", o))]
    hooks += [enc.project_features.register_forward_hook(
        lambda m, i, o: captured.__setitem__("local", o))]
    for bi, blk in enumerate(model.blocks):
        hooks.append(blk.register_forward_hook(
            lambda m, i, o, bi=bi: captured.__setitem__(f"b{bi}", o[0])))
    n_extra = conf["modalities"]["audio"]["num_extra_tokens"]
    hidden, final, local = [], [], []
    with torch.no_grad():
        for row in audio:  # FunASR's inference(): per-utterance layer norm, batch of one
            source = torch.from_numpy(row)
            if conf.get("normalize", False):
                source = torch.nn.functional.layer_norm(source, source.shape)
            res = model.extract_features(source.view(1, -1), padding_mask=None)
            states = [captured["ctx"]] + [captured[f"b{i}"] for i in range(len(model.blocks))]
            hidden.append(torch.stack([s[0, n_extra:] for s in states]))
            final.append(res["x"][0])
            local.append(captured["local"][0])
    for h in hooks:
        h.remove()
    hs = torch.stack(hidden, 1).numpy()  # (depth + 1, B, T, C)
    x = torch.stack(final).numpy()
    return model, weights, {"hidden_states": hs, "x": x, "utterance": x.mean(1),
                            "local_features": torch.stack(local).numpy()}


# --------------------------------------------------------------------------------- main

def write_yaml_conf(path, conf):
    """The distribution's config.yaml layout: `model: Emotion2vec` and a `model_conf` mapping."""
    def emit(d, indent):
        lines = []
        for k, v in d.items():
            pad = "    " * indent
            if isinstance(v, dict):
                lines.append(f"{pad}{k}:")
                lines += emit(v, indent + 1)
            elif v is None:
                lines.append(f"{pad}{k}: null")
            elif isinstance(v, bool):
                lines.append(f"{pad}{k}: {'true' if v else 'false'}")
            elif isinstance(v, str):
                lines.append(f"{pad}{k}: '{v}'" if any(c in v for c in "[]():*+,") else f"{pad}{k}: {v}")
            else:
                lines.append(f"{pad}{k}: {v!r}")
        return lines
    text = ["# emotion2vec configuration in the layout of the official config.yaml",
            "model: Emotion2vec", "model_conf:"] + emit(conf, 1)
    with open(path, "w") as f:
        f.write("\n".join(text) + "\n")


def do_tiny(args, Emotion2vec):
    import transformers
    out = os.path.join(args.work, "fixtures")
    os.makedirs(out, exist_ok=True)
    audio = make_audio(2, 20000, seed=7)
    meta = {"torch": torch.__version__, "transformers": transformers.__version__}
    for i, (name, over, classic_names) in enumerate(tiny_wavlm_cases()):
        cfg = wavlm_config("tiny", **over)
        _, weights, exp = run_wavlm(cfg, 100 + i, audio)
        check_convert_wavlm(weights, cfg.to_dict(), name)
        if classic_names:
            weights = {k.replace("parametrizations.weight.original0", "weight_g")
                       .replace("parametrizations.weight.original1", "weight_v"): v
                       for k, v in weights.items()}
        save_safetensors(os.path.join(out, name + ".safetensors"), weights)
        cfg.to_json_file(os.path.join(out, name + ".json"))
        np.savez(os.path.join(out, name + ".npz"), audio=audio, **exp)
        print(name, {k: v.shape for k, v in exp.items()}, "keys", len(weights), flush=True)
    conf = tiny_e2v_conf()
    _, weights, exp = run_e2v(Emotion2vec, conf, 200, audio)
    weights = {k: v for k, v in weights.items() if ".decoder." not in k}
    save_safetensors(os.path.join(out, "emotion2vec_tiny.safetensors"), weights)
    write_yaml_conf(os.path.join(out, "emotion2vec_tiny.yaml"), conf)
    np.savez(os.path.join(out, "emotion2vec_tiny.npz"), audio=audio, **exp)
    print("emotion2vec_tiny", {k: v.shape for k, v in exp.items()}, flush=True)
    with open(os.path.join(out, "README.json"), "w") as f:
        json.dump(dict(meta, generator="tests/backbones/make_fixtures.py --tiny"), f, indent=1)


def check_convert_wavlm(weights, cfg, name):
    """The converter's architecture table must accept the reference's own state dict."""
    from convert_weights import convert_wavlm
    try:
        convert_wavlm(dict(weights), cfg)
        print(name, "convert_weights accepts the reference state dict", flush=True)
    except Exception as e:
        print(name, "convert_weights REJECTS the reference state dict:", e, flush=True)


def do_full(args, Emotion2vec):
    audio = make_audio(1, 24000, seed=11)
    cases = [("wavlm_base_plus", lambda: run_wavlm(wavlm_config("base-plus"), 300, audio)),
             ("wavlm_large", lambda: run_wavlm(wavlm_config("large"), 301, audio))]
    if Emotion2vec is not None:
        cases.append(("emotion2vec_base",
                      lambda: run_e2v(Emotion2vec, E2V_BASE_CONF, 302, audio, drop_decoder=True)))
    for name, fn in cases:
        t0 = time.time()
        model, weights, exp = fn()
        keys = {"seed": {"wavlm_base_plus": 300, "wavlm_large": 301, "emotion2vec_base": 302}[name],
                "keys": [[k, list(v.shape)] for k, v in sorted(weights.items())]}
        if name.startswith("wavlm"):
            keys["config"] = model.config.to_dict()
        else:
            keys["config"] = E2V_BASE_CONF
        if name.startswith("wavlm"):
            check_convert_wavlm(weights, model.config.to_dict(), name)
        os.makedirs(os.path.join(args.work, "full"), exist_ok=True)
        with open(os.path.join(args.work, "full", name + "_keys.json"), "w") as f:
            json.dump(keys, f)
        np.savez(os.path.join(args.out, name + "_expected.npz"), audio=audio, **exp)
        print(name, "done in %.1fs" % (time.time() - t0), {k: v.shape for k, v in exp.items()},
              flush=True)


def do_regen(path, out):
    """Rebuilds a full-size random checkpoint from a *_keys.json written by --full."""
    with open(path) as f:
        keys = json.load(f)
    weights = fill_random([(k, tuple(s)) for k, s in keys["keys"]], keys["seed"])
    save_safetensors(out + ".safetensors", weights)
    with open(out + ".json", "w") as f:
        cfg = dict(keys["config"])
        if "modalities" in cfg:
            cfg["model_type"] = "emotion2vec"
        json.dump(cfg, f, indent=1)


def bench(fn, sync, warmup=3, iters=10):
    for _ in range(warmup):
        fn()
    sync()
    t0 = time.perf_counter()
    for _ in range(iters):
        fn()
    sync()
    return (time.perf_counter() - t0) / iters * 1000.0


def do_bench(args, Emotion2vec):
    from transformers import WavLMModel
    dev = "cuda" if torch.cuda.is_available() else "cpu"
    sync = torch.cuda.synchronize if dev == "cuda" else (lambda: None)
    x = torch.from_numpy(make_audio(1, 160000, seed=3)).to(dev)
    res = {"device": torch.cuda.get_device_name() if dev == "cuda" else "cpu",
           "torch": torch.__version__, "audio_s": 10.0}
    wl = WavLMModel(wavlm_config("base-plus")).eval().to(dev)
    models = [("wavlm_base_plus", lambda: wl(x, output_hidden_states=True))]
    if Emotion2vec is not None:
        conf = json.loads(json.dumps(E2V_BASE_CONF))
        conf["modalities"]["audio"]["decoder"] = None
        e2v = Emotion2vec(model_conf=conf).eval().to(dev)
        xn = torch.nn.functional.layer_norm(x[0], x[0].shape).view(1, -1)
        models.append(("emotion2vec_base", lambda: e2v.extract_features(xn, padding_mask=None)))
    for name, fn in models:
        for prec in ("fp32", "bf16_autocast"):
            try:
                with torch.inference_mode(), torch.autocast(
                        device_type=dev, dtype=torch.bfloat16, enabled=prec != "fp32"):
                    res[f"{name}_{prec}_ms"] = bench(fn, sync)
            except Exception as e:
                res[f"{name}_{prec}_error"] = repr(e)[:300]
        print(name, res, flush=True)
    with open(os.path.join(args.out, "python_bench.json"), "w") as f:
        json.dump(res, f, indent=1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--funasr", default=None)
    ap.add_argument("--tiny", action="store_true")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--bench", action="store_true")
    ap.add_argument("--regen", default=None, help="*_keys.json -> <out>.safetensors + <out>.json")
    args = ap.parse_args()
    if args.regen:
        do_regen(args.regen, args.out)
        return
    os.makedirs(args.out, exist_ok=True)
    import tempfile
    args.work = tempfile.mkdtemp()
    Emotion2vec = install_funasr(args.funasr) if args.funasr else None
    torch.manual_seed(0)
    steps = [("tiny", do_tiny), ("full", do_full), ("bench", do_bench)]
    failed = False
    for flag, fn in steps:
        if getattr(args, flag):
            try:
                fn(args, Emotion2vec)
            except Exception:
                import traceback
                traceback.print_exc()
                failed = True
    with tarfile.open(os.path.join(args.out, "fixtures.tar"), "w") as tar:
        tar.add(args.work, arcname=".")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
