#include "ethead/nn/attention.h"

#include <ATen/ATen.h>
#include <torch/nn/init.h>
#include <torch/version.h>

#include <cmath>

#include "ethead/core/error.h"
#include "ethead/nn/linear.h"

namespace ethead::nn {

at::Tensor MergeMasks(const at::Tensor& attn_mask, const at::Tensor& key_padding_mask) {
  at::Tensor mask;
  if (attn_mask.defined()) {
    ETHEAD_CHECK(attn_mask.dim() == 2 || attn_mask.dim() == 3,
                 "attention mask must be (Lq, Lk) or (B, Lq, Lk), got ", attn_mask.sizes());
    mask = attn_mask.dim() == 3 ? attn_mask.unsqueeze(1) : attn_mask;  // (B, 1, Lq, Lk)
  }
  if (key_padding_mask.defined()) {
    ETHEAD_CHECK(key_padding_mask.dim() == 2, "key padding mask must be (B, Lk), got ",
                 key_padding_mask.sizes());
    at::Tensor pad = key_padding_mask.unsqueeze(1).unsqueeze(2);  // (B, 1, 1, Lk)
    if (!mask.defined()) {
      mask = pad;
    } else if (mask.scalar_type() == at::kBool && pad.scalar_type() == at::kBool) {
      mask = mask.logical_or(pad);
    } else {
      auto to_additive = [](const at::Tensor& m, at::ScalarType t) {
        if (m.scalar_type() != at::kBool) return m.to(t);
        return at::zeros(m.sizes(), m.options().dtype(t))
            .masked_fill(m, -std::numeric_limits<double>::infinity());
      };
      const at::ScalarType t =
          mask.scalar_type() != at::kBool ? mask.scalar_type() : pad.scalar_type();
      mask = to_additive(mask, t) + to_additive(pad, t);
    }
  }
  return mask;
}

at::Tensor ScaledDotProductAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v,
                                     const at::Tensor& mask, double dropout_p, bool training) {
  const double p = training ? dropout_p : 0.0;
#if TORCH_VERSION_MAJOR >= 2
  c10::optional<at::Tensor> m;
  if (mask.defined()) {
    // SDPA's boolean masks mark what may be attended; ours mark what may not.
    m = mask.scalar_type() == at::kBool ? mask.logical_not() : mask.to(q.scalar_type());
  }
  return at::scaled_dot_product_attention(q, k, v, m, p);
#else
  at::Tensor logits = at::matmul(q, k.transpose(-2, -1)) * (1.0 / std::sqrt(double(q.size(-1))));
  if (mask.defined()) {
    if (mask.scalar_type() == at::kBool) {
      logits = logits.masked_fill(mask, -std::numeric_limits<double>::infinity());
    } else {
      logits = logits + mask.to(logits.scalar_type());
    }
  }
  at::Tensor w = at::softmax(logits, -1);
  if (p > 0) w = at::dropout(w, p, /*train=*/true);
  return at::matmul(w, v);
#endif
}

MultiheadAttentionImpl::MultiheadAttentionImpl(MultiheadAttentionOptions options_)
    : options(std::move(options_)) {
  reset();
}

void MultiheadAttentionImpl::reset() {
  const int64_t e = options.embed_dim(), h = options.num_heads();
  ETHEAD_CHECK(e > 0 && h > 0 && e % h == 0, "attention: embed_dim ", e,
               " must be a positive multiple of num_heads ", h);
  in_proj_weight = register_parameter("in_proj_weight", at::empty({3 * e, e}));
  torch::nn::init::xavier_uniform_(in_proj_weight);
  if (options.bias()) {
    in_proj_bias = register_parameter("in_proj_bias", at::zeros({3 * e}));
  }
  out_proj = register_module(
      "out_proj", torch::nn::Linear(torch::nn::LinearOptions(e, e).bias(options.bias())));
  if (options.bias()) torch::nn::init::zeros_(out_proj->bias);
}

at::Tensor MultiheadAttentionImpl::InProj(const at::Tensor& x, int64_t from, int64_t n) const {
  return at::linear(x, in_proj_weight.narrow(0, from, n),
                    in_proj_bias.defined() ? in_proj_bias.narrow(0, from, n) : at::Tensor());
}

at::Tensor MultiheadAttentionImpl::forward(const at::Tensor& query, const at::Tensor& key,
                                           const at::Tensor& value, const at::Tensor& attn_mask,
                                           const at::Tensor& key_padding_mask) {
  const int64_t e = options.embed_dim(), h = options.num_heads(), d = e / h;
  const int64_t b = query.size(0), lq = query.size(1), lk = key.size(1);
  at::Tensor q, k, v;
  if (query.is_same(key) && key.is_same(value)) {
    auto qkv = at::linear(query, in_proj_weight, in_proj_bias).chunk(3, -1);
    q = qkv[0], k = qkv[1], v = qkv[2];
  } else if (key.is_same(value)) {
    q = InProj(query, 0, e);
    auto kv = InProj(key, e, 2 * e).chunk(2, -1);
    k = kv[0], v = kv[1];
  } else {
    q = InProj(query, 0, e);
    k = InProj(key, e, e);
    v = InProj(value, 2 * e, e);
  }
  auto heads = [&](const at::Tensor& x, int64_t len) {
    return x.view({b, len, h, d}).transpose(1, 2);  // (B, H, L, D)
  };
  at::Tensor out = ScaledDotProductAttention(heads(q, lq), heads(k, lk), heads(v, lk),
                                             MergeMasks(attn_mask, key_padding_mask),
                                             options.dropout(), is_training());
  return Linear(out_proj, out.transpose(1, 2).reshape({b, lq, e}));
}

at::Tensor MultiheadAttentionImpl::ForwardAligned(const at::Tensor& value) {
  const int64_t e = options.embed_dim(), h = options.num_heads();
  ETHEAD_CHECK(value.dim() == 3 && value.size(2) == e, "attention: value must be (B, L, ", e,
               "), got ", value.sizes());
  at::Tensor v = InProj(value, 2 * e, e);
  const double p = options.dropout();
  if (is_training() && p > 0) {
    const int64_t b = value.size(0), l = value.size(1);
    const at::Tensor keep = at::empty({b, l, h, 1}, v.options()).bernoulli_(1.0 - p) / (1.0 - p);
    v = (v.view({b, l, h, e / h}) * keep).view({b, l, e});
  }
  return Linear(out_proj, v);
}

}  // namespace ethead::nn
