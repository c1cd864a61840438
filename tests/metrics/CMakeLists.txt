ethead_add_test(metrics_test
  SOURCES vertex_metrics_test.cc head_metrics_test.cc report_test.cc folder_eval_test.cc
          flame_skinner_test.cc
  DEPS ethead::metrics)
