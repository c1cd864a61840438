ethead_add_component(metrics
  SOURCES evaluator.cc folder_eval.cc head_metrics.cc kinetic.cc rotation_util.cc tensor_util.cc
          vertex_metrics.cc
  PUBLIC_DEPS ethead::core ethead::io Eigen3::Eigen)
