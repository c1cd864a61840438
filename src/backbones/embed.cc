#include "ethead/backbones/embed.h"

#include <ATen/ATen.h>
#include <torch/types.h>

#include "ethead/backbones/align.h"
#include "ethead/backbones/emotion2vec.h"
#include "ethead/backbones/wavlm.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/rates.h"
#include "ethead/io/state_dict.h"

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

  torch::nn::Module& module() const {
    return wavlm ? static_cast<torch::nn::Module&>(*wavlm.ptr())
                 : static_cast<torch::nn::Module&>(*e2v.ptr());
  }
  // Hidden states of x (B, S) and the "last" one.
  std::pair<std::vector<at::Tensor>, at::Tensor> Run(const at::Tensor& x) const {
    if (wavlm) {
      auto out = wavlm.ptr()->forward(x);
      return {std::move(out.hidden_states), out.last_hidden_state};
    }
    auto out = e2v.ptr()->forward(x);
    at::Tensor last = out.hidden_states.back();
    return {std::move(out.hidden_states), last};
  }
  at::Tensor Chosen(const std::vector<at::Tensor>& states, const at::Tensor& last) const {
    const std::string& layer = options.layer;
    if (layer == "all") return at::cat(states, 0);
    if (layer == "last") return last;
    return states.at(std::stoll(layer));
  }
};

Embedder::Embedder(const EmbedOptions& options) : impl_(std::make_unique<Impl>()) {
  options.Validate();
  impl_->options = options;
  impl_->device = ParseDevice(options.device);
  if (options.model == "wavlm") {
    impl_->wavlm = LoadWavLM(options.weights, options.config);
    impl_->wavlm->to(impl_->device);
    impl_->layers = impl_->wavlm->options.num_hidden_layers + 1;
  } else {
    impl_->e2v = LoadEmotion2vec(options.weights, options.config);
    impl_->e2v->to(impl_->device);
    impl_->layers = impl_->e2v->options.depth + 1;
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
  const auto [states, last] = impl_->Run(x);
  at::Tensor chosen = impl_->Chosen(states, last);  // (1, T, C) or (L + 1, T, C)
  io::TensorMap result;
  if (impl_->e2v) result["utterance"] = (o.layer == "all" ? last : chosen)[0].mean(0).cpu();
  if (o.fps > 0) chosen = AlignToMotion(chosen, n, kSpeechRate, o.fps);
  result["features"] = (o.layer == "all" ? chosen : chosen[0]).contiguous().cpu();
  result["frame_rate"] = at::scalar_tensor(o.fps > 0 ? o.fps : kSpeechRate / 320.0, at::kDouble);
  result["num_samples"] = at::scalar_tensor(n, at::kLong);
  return result;
}

at::Tensor Embedder::Forward(const at::Tensor& waveform, int64_t frames) const {
  ETHEAD_CHECK(impl_->options.layer != "all", "fine-tuning needs one layer, not \"all\"");
  ETHEAD_CHECK(waveform.dim() == 2, "backbone: waveform must be (B, S), got ", waveform.sizes());
  const auto [states, last] = impl_->Run(waveform.to(impl_->device));
  return ResampleFrames(impl_->Chosen(states, last), frames);
}

void Embedder::SetFineTuning(int64_t emotion2vec_blocks) {
  if (impl_->wavlm) {
    for (auto& p : impl_->wavlm->parameters()) p.set_requires_grad(true);
    impl_->wavlm->FreezeFeatureExtractor(true);
  } else {
    impl_->e2v->TrainOnlyLastBlocks(emotion2vec_blocks);
  }
}

std::vector<std::pair<std::string, at::Tensor>> Embedder::TrainableParameters(
    const std::string& prefix) const {
  std::vector<std::pair<std::string, at::Tensor>> out;
  for (const auto& p : impl_->module().named_parameters())
    if (p.value().requires_grad()) out.emplace_back(prefix + p.key(), p.value());
  return out;
}

io::TensorMap Embedder::State(const std::string& prefix) const {
  return io::StateOf(io::ModuleTensors(impl_->module(), prefix), /*cpu=*/true);
}

void Embedder::LoadState(const io::TensorMap& tensors, const std::string& prefix,
                         const std::string& origin) {
  io::StateLoad how;
  how.prefix = prefix;
  how.strict = false;  // a checkpoint holds the generators and the other backbone too
  io::LoadState(io::ModuleTensors(impl_->module()), tensors, origin, how);
}

}  // namespace ethead::backbones
