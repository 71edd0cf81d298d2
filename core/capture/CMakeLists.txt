# capture: capture folders and their ground truth, accuracy against it, fit results and their JSON,
# and recorded sequences imported from the common multi-view layouts.
scape_add_library(NAME scape_capture
  SRCS accuracy.cc capture.cc capture_import.cc fit_json.cc fit_output.cc fit_report.cc
       gltf_export.cc
  PUBLIC_LINK_LIBS scape_fit scape_measure scape_synth scape_camera nlohmann_json::nlohmann_json
  PRIVATE_LINK_LIBS scape_silhouette opencv_imgcodecs opencv_imgproc opencv_videoio
                    TinyGLTF::TinyGLTF)
