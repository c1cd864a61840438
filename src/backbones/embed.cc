#include "ethead/backbones/embed.h"

#include <ATen/ATen.h>
#include <torch/types.h>

#include "ethead/backbones/align.h"
#include "ethead/backbones/emotion2vec.h"
#include "ethead/backbones/wavlm.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"

namespace ethead::backbones {

void EmbedOptions::Validate() const {
  ETHEAD_CHECK(model == "wavlm" || model == "emotion2vec",
               "--model must be wavlm or emotion2vec, got '", model, "'");
  ETHEAD_CHECK(!weights.empty(), "no weights file given");
  ETHEAD_CHECK(fps >= 0, "fps must be >= 0 (0 keeps 50 Hz), got ", fps);
  if (layer != "last" && layer != "all") {
    bool digits = !layer.empty();
    for (char c : layer) digits = digits && c >= '0' && c <= '9';
    ETHEAD_CHECK(digits, "--layer must be 'last', 'all' or a number, got '", layer, "'");
  }
}

struct Embedder::Impl {
  EmbedOptions options;
  c10::Device device{c10::kCPU};
  WavLM wavlm{nullptr};
  Emotion2vec e2v{nullptr};
  int64_t layers = 0;
};

Embedder::Embedder(const EmbedOptions& options) : impl_(std::make_unique<Impl>()) {
  options.Validate();
  impl_->options = options;
  impl_->device = ParseDevice(options.device);
  if (options.model == "wavlm") {
    impl_->wavlm = LoadWavLM(options.weights, options.config);
    impl_->wavlm->to(impl_->device);
    impl_->layers = impl_->wavlm->config().num_hidden_layers + 1;
  } else {
    impl_->e2v = LoadEmotion2vec(options.weights, options.config);
    impl_->e2v->to(impl_->device);
    impl_->layers = impl_->e2v->config().depth + 1;
  }
  if (options.layer != "last" && options.layer != "all") {
    const int64_t idx = std::stoll(options.layer);
    ETHEAD_CHECK(idx < impl_->layers, "--layer ", idx, " is out of range: '", options.weights,
                 "' has hidden states 0..", impl_->layers - 1);
  }
}

Embedder::~Embedder() = default;

int64_t Embedder::num_layers() const { return impl_->layers; }
const c10::Device& Embedder::device() const { return impl_->device; }

io::TensorMap Embedder::Embed(const float* signal, int64_t n) const {
  torch::InferenceMode guard;
  const auto& o = impl_->options;
  at::Tensor x = at::from_blob(const_cast<float*>(signal), {1, n}, at::kFloat)
                     .to(impl_->device, /*non_blocking=*/false, /*copy=*/true);
  std::vector<at::Tensor> states;
  at::Tensor last;
  if (impl_->wavlm) {
    auto out = impl_->wavlm->forward(x);
    states = std::move(out.hidden_states);
    last = out.last_hidden_state;
  } else {
    auto out = impl_->e2v->forward(x);
    states = std::move(out.hidden_states);
    last = states.back();
  }
  at::Tensor chosen;  // (1, T, C) or (L + 1, T, C)
  if (o.layer == "all") {
    chosen = at::cat(states, 0);
  } else if (o.layer == "last") {
    chosen = last;
  } else {
    chosen = states.at(std::stoll(o.layer));
  }
  io::TensorMap result;
  if (impl_->e2v) result["utterance"] = (o.layer == "all" ? last : chosen)[0].mean(0).cpu();
  if (o.fps > 0) chosen = AlignToMotion(chosen, n, 16000.0, o.fps);
  result["features"] = (o.layer == "all" ? chosen : chosen[0]).contiguous().cpu();
  result["frame_rate"] = at::scalar_tensor(o.fps > 0 ? o.fps : 16000.0 / 320.0, at::kDouble);
  result["num_samples"] = at::scalar_tensor(n, at::kLong);
  return result;
}

}  // namespace ethead::backbones
