# latent: the joint speech–motion latent space (docs/latent.md): the motion
# encoders E_fm and E_hm, InfoNCE, L_emo, the consistency metric. Its
# dependencies stop at mase, nn and flame: the generators' trainer links it.
ethead_add_component(latent
  SOURCES config.cc consistency.cc latent_space.cc
  PUBLIC_DEPS ethead::core ethead::io ethead::nn ethead::mase ethead::flame)
