# Pure computation: geometry, camera, lock-in, mesh... Depends only on core.
add_library(thermocell_reconstruction STATIC
  rigid.cpp
  frames.cpp
  camera.cpp
  thermal.cpp
  geometry.cpp
  pnp.cpp
  pnp_dlt.cpp
  pnp_epnp.cpp
  pnp_lhm.cpp
  pnp_refine.cpp
  handeye.cpp
  intrinsic_calibration.cpp
  lockin.cpp
  record.cpp
  spots.cpp
  mesh.cpp
  mesh_io.cpp
  cad_import.cpp
  projection.cpp
  texture.cpp
  outline.cpp
  overlay.cpp
  model_export.cpp
  image_png.cpp
  overview.cpp
  field_io.cpp
  tiff_header.cpp
  plan_generator.cpp
  pose_selection.cpp
  projector_reach.cpp
  pipeline/pipeline.cpp)
thermocell_target_defaults(thermocell_reconstruction)
target_link_libraries(thermocell_reconstruction PUBLIC thermocell_core Eigen3::Eigen opencv_core opencv_imgproc opencv_calib3d opencv_imgcodecs
  PUBLIC nlohmann_json::nlohmann_json)
# OpenCASCADE's headers are not written for our warnings: included as system headers.
target_include_directories(thermocell_reconstruction SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
target_link_libraries(thermocell_reconstruction PRIVATE TKSTEP TKIGES TKXSBase TKMesh TKShHealing TKBRep TKG3d TKMath TKernel)
# The lock-in accumulation is the hot loop of every field: full vectorisation.
set_source_files_properties(lockin.cpp PROPERTIES COMPILE_OPTIONS "-O3")
