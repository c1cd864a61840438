#!/usr/bin/env python3
"""Converts published speech-backbone checkpoints to .safetensors + config.json.

    convert_weights.py --model wavlm  pytorch_model.bin|HF_FOLDER  OUT [--config config.json]
    convert_weights.py --model emotion2vec  model.pt  OUT [--config config.yaml]

WavLM: the HF `pytorch_model.bin` (a state dict written by torch.save); a `wavlm.` prefix
(task heads such as WavLMForCTC) is stripped and heads, quantiser and masking vectors are
dropped. The config is HF's config.json (next to the .bin, or --config).

emotion2vec: the official checkpoint (a dict with the weights under `model`); the architecture
comes from --config (the distribution's config.yaml, its `model_conf` section, or a JSON file),
else from a config entry inside the checkpoint (`cfg`/`config`/`model_conf`). The pre-training
decoder, EMA copies and the classification head are dropped.

OUT is a folder (written as OUT/model.safetensors + OUT/config.json) or a path ending in
.safetensors (its config is written beside it as config.json). Every missing key, unexpected
key and shape mismatch against the architecture of the config is listed before failing.
Only numpy and torch are needed (the safetensors writer is below).
"""
import argparse
import ast
import json
import os
import struct
import sys

import numpy as np
import torch

_DTYPES = {
    torch.float32: "F32", torch.float16: "F16", torch.bfloat16: "BF16",
    torch.float64: "F64", torch.int64: "I64", torch.int32: "I32", torch.uint8: "U8",
    torch.int8: "I8", torch.bool: "BOOL",
}
_TORCH = {v: k for k, v in _DTYPES.items()}


class ConvertError(Exception):
    pass


def save_safetensors(path, tensors, metadata=None):
    """Writes a dict of CPU tensors in the safetensors layout (sorted names, header padded to 8)."""
    header = {}
    blobs = []
    offset = 0
    for name in sorted(tensors):
        t = tensors[name].detach().cpu().contiguous()
        if t.dtype not in _DTYPES:
            raise ConvertError(f"tensor '{name}': unsupported dtype {t.dtype}")
        raw = t.reshape(-1).view(torch.uint8).numpy().tobytes() if t.numel() else b""
        header[name] = {"dtype": _DTYPES[t.dtype], "shape": list(t.shape),
                        "data_offsets": [offset, offset + len(raw)]}
        blobs.append(raw)
        offset += len(raw)
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * ((8 - len(text) % 8) % 8)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for b in blobs:
            f.write(b)
    os.replace(tmp, path)


def load_safetensors(path):
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8:8 + n])
    out = {}
    base = 8 + n
    for name, info in header.items():
        if name == "__metadata__":
            continue
        b, e = info["data_offsets"]
        dtype = _TORCH[info["dtype"]]
        buf = bytearray(data[base + b:base + e])
        t = torch.frombuffer(buf, dtype=torch.uint8) if buf else torch.empty(0, dtype=torch.uint8)
        out[name] = t.view(dtype).reshape(info["shape"]).clone()
    return out


# ---------------------------------------------------------------- expected architectures

def wavlm_expected(cfg):
    """name -> shape of every tensor WavLMModel (HF) needs, for one config.json dict."""
    c = dict(cfg)
    conv_dim, conv_kernel = c.get("conv_dim", [512] * 7), c.get("conv_kernel", [10, 3, 3, 3, 3, 2, 2])
    conv_bias = c.get("conv_bias", False)
    norm = c.get("feat_extract_norm", "group")
    h = c.get("hidden_size", 768)
    heads = c.get("num_attention_heads", 12)
    inter = c.get("intermediate_size", 3072)
    k = c.get("num_conv_pos_embeddings", 128)
    groups = c.get("num_conv_pos_embedding_groups", 16)
    layers = c.get("num_hidden_layers", 12)
    buckets = c.get("num_buckets", 320)
    e = {}
    for i, (d, kk) in enumerate(zip(conv_dim, conv_kernel)):
        cin = 1 if i == 0 else conv_dim[i - 1]
        p = f"feature_extractor.conv_layers.{i}."
        e[p + "conv.weight"] = (d, cin, kk)
        if conv_bias:
            e[p + "conv.bias"] = (d,)
        if norm == "layer" or (norm == "group" and i == 0):
            e[p + "layer_norm.weight"] = (d,)
            e[p + "layer_norm.bias"] = (d,)
    e["feature_projection.layer_norm.weight"] = (conv_dim[-1],)
    e["feature_projection.layer_norm.bias"] = (conv_dim[-1],)
    e["feature_projection.projection.weight"] = (h, conv_dim[-1])
    e["feature_projection.projection.bias"] = (h,)
    e["encoder.pos_conv_embed.conv.weight_g"] = (1, 1, k)
    e["encoder.pos_conv_embed.conv.weight_v"] = (h, h // groups, k)
    e["encoder.pos_conv_embed.conv.bias"] = (h,)
    e["encoder.layer_norm.weight"] = (h,)
    e["encoder.layer_norm.bias"] = (h,)
    for i in range(layers):
        p = f"encoder.layers.{i}."
        for n in ("q_proj", "k_proj", "v_proj", "out_proj"):
            e[p + f"attention.{n}.weight"] = (h, h)
            e[p + f"attention.{n}.bias"] = (h,)
        e[p + "attention.gru_rel_pos_const"] = (1, heads, 1, 1)
        e[p + "attention.gru_rel_pos_linear.weight"] = (8, h // heads)
        e[p + "attention.gru_rel_pos_linear.bias"] = (8,)
        if i == 0:
            e[p + "attention.rel_attn_embed.weight"] = (buckets, heads)
        for n in ("layer_norm", "final_layer_norm"):
            e[p + n + ".weight"] = (h,)
            e[p + n + ".bias"] = (h,)
        e[p + "feed_forward.intermediate_dense.weight"] = (inter, h)
        e[p + "feed_forward.intermediate_dense.bias"] = (inter,)
        e[p + "feed_forward.output_dense.weight"] = (h, inter)
        e[p + "feed_forward.output_dense.bias"] = (h,)
    return e


def parse_feature_encoder_spec(spec):
    """'[(512, 10, 5)] + [(512, 3, 2)] * 4' -> [(512,10,5),(512,3,2),...] without eval()."""
    layers = []
    for term in spec.split("+"):
        term = term.strip()
        times = 1
        if "*" in term:
            term, n = term.rsplit("*", 1)
            times = int(n.strip())
            term = term.strip()
        items = ast.literal_eval(term)
        layers += [tuple(x) for x in items] * times
    return layers


def e2v_expected(conf):
    d = conf["embed_dim"]
    audio = conf["modalities"]["audio"]
    mlp = int(d * conf.get("mlp_ratio", 4.0))
    spec = parse_feature_encoder_spec(audio["feature_encoder_spec"])
    e = {}
    P = "modality_encoders.AUDIO."
    cin = 1
    for i, (dim, k, _) in enumerate(spec):
        e[P + f"local_encoder.conv_layers.{i}.0.weight"] = (dim, cin, k)
        e[P + f"local_encoder.conv_layers.{i}.2.1.weight"] = (dim,)
        e[P + f"local_encoder.conv_layers.{i}.2.1.bias"] = (dim,)
        cin = dim
    e[P + "project_features.1.weight"] = (cin,)
    e[P + "project_features.1.bias"] = (cin,)
    e[P + "project_features.2.weight"] = (d, cin)
    e[P + "project_features.2.bias"] = (d,)
    depth = audio["conv_pos_depth"]
    k = max(3, audio["conv_pos_width"] // depth)
    for i in range(depth):
        e[P + f"relative_positional_encoder.{i + 1}.0.weight"] = (d, d // audio["conv_pos_groups"], k)
        e[P + f"relative_positional_encoder.{i + 1}.0.bias"] = (d,)
    e[P + "extra_tokens"] = (1, audio["num_extra_tokens"], d)
    e[P + "alibi_scale"] = (1, 1, audio["num_alibi_heads"], 1, 1)
    e[P + "context_encoder.norm.weight"] = (d,)
    e[P + "context_encoder.norm.bias"] = (d,)

    def block(p):
        e[p + "norm1.weight"] = (d,)
        e[p + "norm1.bias"] = (d,)
        e[p + "norm2.weight"] = (d,)
        e[p + "norm2.bias"] = (d,)
        e[p + "attn.qkv.weight"] = (3 * d, d)
        e[p + "attn.qkv.bias"] = (3 * d,)
        e[p + "attn.proj.weight"] = (d, d)
        e[p + "attn.proj.bias"] = (d,)
        e[p + "mlp.fc1.weight"] = (mlp, d)
        e[p + "mlp.fc1.bias"] = (mlp,)
        e[p + "mlp.fc2.weight"] = (d, mlp)
        e[p + "mlp.fc2.bias"] = (d,)

    for i in range(audio["prenet_depth"]):
        block(P + f"context_encoder.blocks.{i}.")
    for i in range(conf["depth"]):
        block(f"blocks.{i}.")
    return e


def _wavlm_ignored(name):
    return (name in ("masked_spec_embed", "project_q.weight", "project_q.bias",
                     "project_hid.weight", "project_hid.bias")
            or name.startswith(("quantizer.", "lm_head.", "projector.", "classifier.",
                                "tdnn.", "feature_extractor_adapter.", "objective.", "adapter.")))


def _e2v_ignored(name):
    return (name.startswith(("modality_encoders.AUDIO.decoder.", "_ema", "ema.", "proj.",
                             "modality_encoders.AUDIO.alibi_bias"))
            or ".ema." in name)


def check_and_select(state, expected, ignored, what):
    """Returns the tensors of `expected`; raises listing every problem."""
    missing = sorted(k for k in expected if k not in state)
    unexpected = sorted(k for k in state if k not in expected and not ignored(k))
    mismatched = sorted(f"{k}: checkpoint {tuple(state[k].shape)}, expected {tuple(expected[k])}"
                        for k in expected if k in state and tuple(state[k].shape) != tuple(expected[k]))
    if missing or unexpected or mismatched:
        lines = [f"the checkpoint does not match the {what} architecture of its config:"]
        if missing:
            lines.append(f"  {len(missing)} missing key(s): " + ", ".join(missing))
        if unexpected:
            lines.append(f"  {len(unexpected)} unexpected key(s): " + ", ".join(unexpected))
        if mismatched:
            lines.append(f"  {len(mismatched)} shape mismatch(es): " + "; ".join(mismatched))
        raise ConvertError("\n".join(lines))
    return {k: state[k].float() if state[k].is_floating_point() else state[k] for k in expected}


def _fold_weight_norm_names(state):
    """torch>=2.1 parametrizations names -> the classic weight_g/weight_v names."""
    out = {}
    for k, v in state.items():
        k = k.replace("conv.parametrizations.weight.original0", "conv.weight_g")
        k = k.replace("conv.parametrizations.weight.original1", "conv.weight_v")
        out[k] = v
    return out


def convert_wavlm(state, config):
    if any(k.startswith("modality_encoders.") for k in state):
        raise ConvertError("this is an emotion2vec checkpoint, not WavLM (use --model emotion2vec)")
    if config.get("model_type", "wavlm") != "wavlm":
        raise ConvertError(f"config.json has model_type '{config.get('model_type')}', not 'wavlm'")
    state = {(k[len("wavlm."):] if k.startswith("wavlm.") else k): v for k, v in state.items()}
    state = _fold_weight_norm_names(state)
    return check_and_select(state, wavlm_expected(config), _wavlm_ignored, "WavLM"), dict(config)


def convert_emotion2vec(state, conf):
    if any(k.startswith(("feature_extractor.", "wavlm.")) for k in state):
        raise ConvertError("this is a WavLM checkpoint, not emotion2vec (use --model wavlm)")
    tensors = check_and_select(state, e2v_expected(conf), _e2v_ignored, "emotion2vec")
    config = dict(conf)
    config["model_type"] = "emotion2vec"
    return tensors, config


def _plain(v):
    """OmegaConf DictConfig / ListConfig (fairseq checkpoints) -> dict / list."""
    if hasattr(v, "keys") and hasattr(v, "__getitem__"):
        return {str(k): _plain(v[k]) for k in v.keys()}
    if isinstance(v, (list, tuple)) or type(v).__name__ == "ListConfig":
        return [_plain(x) for x in v]
    return v


def _numbers(v):
    if isinstance(v, dict):
        return {k: _numbers(x) for k, x in v.items()}
    if isinstance(v, str):
        try:
            return float(v) if any(c in v for c in ".eE") and not v.startswith("[") else v
        except ValueError:
            return v
    return v


def _load_config_file(path):
    with open(path) as f:
        text = f.read()
    if path.endswith((".yaml", ".yml")):
        import yaml  # PyYAML (python3-yaml)
        data = _numbers(yaml.safe_load(text))  # YAML 1.1 reads 1e-05 as a string
    else:
        data = json.loads(text)
    if isinstance(data, dict) and "model_conf" in data:
        data = data["model_conf"]
    return data


def _torch_load(path):
    try:
        return torch.load(path, map_location="cpu")
    except Exception as e:  # truncated or not a torch file
        raise ConvertError(f"cannot read '{path}' as a torch checkpoint: {e}")


def convert(model, src, out, config_path=None):
    if model == "wavlm":
        if os.path.isdir(src):
            config_path = config_path or os.path.join(src, "config.json")
            src = os.path.join(src, "pytorch_model.bin")
        config_path = config_path or os.path.join(os.path.dirname(src), "config.json")
        if not os.path.exists(config_path):
            raise ConvertError(f"no config.json for '{src}' (looked for '{config_path}'; pass --config)")
        state = _torch_load(src)
        if isinstance(state, dict) and isinstance(state.get("state_dict"), dict):
            state = state["state_dict"]
        if isinstance(state, dict) and isinstance(state.get("model"), dict):
            state = state["model"]  # a training checkpoint: weights under `model`
        tensors, config = convert_wavlm(state, _load_config_file(config_path))
    elif model == "emotion2vec":
        ckpt = _torch_load(src)
        if not isinstance(ckpt, dict) or "model" not in ckpt:
            raise ConvertError(f"'{src}' is not an emotion2vec checkpoint: no 'model' entry")
        conf = None
        if config_path:
            conf = _load_config_file(config_path)
        else:
            for key in ("model_conf", "config", "cfg"):
                if key in ckpt and ckpt[key] is not None:
                    conf = ckpt[key]
                    if isinstance(conf, dict) and "model" in conf and isinstance(conf["model"], dict):
                        conf = conf["model"]  # fairseq-style cfg
                    if isinstance(conf, dict) and "model_conf" in conf:
                        conf = conf["model_conf"]
                    break
            if conf is None:
                side = os.path.join(os.path.dirname(src), "config.yaml")
                if os.path.exists(side):
                    conf = _load_config_file(side)
        if conf is None:
            raise ConvertError(f"no architecture for '{src}': pass --config config.yaml")
        conf = json.loads(json.dumps(_plain(conf), default=str))  # OmegaConf-free plain dict
        tensors, config = convert_emotion2vec(ckpt["model"], conf)
    else:
        raise ConvertError(f"unknown --model '{model}' (wavlm or emotion2vec)")
    if out.endswith(".safetensors"):
        os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
        weights, cfg_out = out, os.path.join(os.path.dirname(out) or ".", "config.json")
    else:
        os.makedirs(out, exist_ok=True)
        weights, cfg_out = os.path.join(out, "model.safetensors"), os.path.join(out, "config.json")
    save_safetensors(weights, tensors, {"format": "pt", "ethead_model": model})
    with open(cfg_out + ".tmp", "w") as f:
        json.dump(config, f, indent=2, sort_keys=True)
    os.replace(cfg_out + ".tmp", cfg_out)
    return weights, cfg_out, len(tensors)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True, choices=["wavlm", "emotion2vec"])
    ap.add_argument("--config", default=None, help="config.json (WavLM) / config.yaml (emotion2vec)")
    ap.add_argument("input")
    ap.add_argument("output")
    a = ap.parse_args(argv)
    try:
        weights, cfg, n = convert(a.model, a.input, a.output, a.config)
    except (ConvertError, OSError, KeyError, ValueError) as e:
        print(f"convert_weights: {a.input}: {e}", file=sys.stderr)
        return 1
    print(f"wrote {n} tensors to {weights} and the config to {cfg}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
