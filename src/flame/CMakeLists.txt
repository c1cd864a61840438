ethead_add_component(flame
  SOURCES flame_model.cc regions.cc rotations.cc sequence.cc synthetic.cc motion_filters.cc
          gltf_export.cc viewer_page.cc
  PUBLIC_DEPS ethead::core ethead::io)
