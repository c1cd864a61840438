ethead_add_component(metrics
  SOURCES evaluator.cc flame_skinner.cc folder_eval.cc head_metrics.cc kinetic.cc tensor_util.cc
          vertex_metrics.cc
  PUBLIC_DEPS ethead::core ethead::io ethead::flame Eigen3::Eigen)
