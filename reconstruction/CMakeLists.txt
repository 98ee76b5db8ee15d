# Pure computation, one folder per module (docs/ARCHITECTURE.md). Depends only on core.
add_library(thermocell_reconstruction STATIC
  geometry/frames.cpp
  geometry/geometry.cpp
  geometry/rigid.cpp
  camera/camera.cpp
  camera/handeye.cpp
  camera/intrinsic_calibration.cpp
  camera/pnp.cpp
  camera/pnp_dlt.cpp
  camera/pnp_epnp.cpp
  camera/pnp_lhm.cpp
  camera/pnp_refine.cpp
  camera/pose_selection.cpp
  camera/projection.cpp
  lockin/lockin.cpp
  lockin/record.cpp
  lockin/tiff_header.cpp
  spots/spots.cpp
  mesh/cad_import.cpp
  mesh/mesh.cpp
  mesh/mesh_io.cpp
  mesh/overlay.cpp
  model/image_png.cpp
  model/model_export.cpp
  model/outline.cpp
  model/overview.cpp
  model/texture.cpp
  model/thermal.cpp
  plan/plan_generator.cpp
  plan/projector_reach.cpp
  pipeline/field_io.cpp
  pipeline/pipeline.cpp
  pod/pod_analysis.cpp)
thermocell_target_defaults(thermocell_reconstruction)
target_link_libraries(thermocell_reconstruction PUBLIC thermocell_core Eigen3::Eigen opencv_core opencv_imgproc opencv_calib3d opencv_imgcodecs
  PUBLIC nlohmann_json::nlohmann_json)
# OpenCASCADE's headers are not written for our warnings: included as system headers.
target_include_directories(thermocell_reconstruction SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(thermocell_reconstruction PRIVATE TKSTEP TKIGES TKXSBase TKMesh TKShHealing TKBRep TKG3d TKMath TKernel)
# The lock-in accumulation is the hot loop of every field: full vectorisation.
set_source_files_properties(lockin/lockin.cpp PROPERTIES COMPILE_OPTIONS "-O3")
