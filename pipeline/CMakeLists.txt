# stipple::pipeline — one file pair per stage, the samplers, the runner. Includes
# nothing of drivers, config, daemon or tools (checked by tests/include_rules).
add_library(stipple_pipeline STATIC
  rectify.cpp
  match.cpp
  triangulate.cpp
  poi_graph.cpp
  normals.cpp
  classify.cpp
  thinning.cpp
  radius.cpp
  naive2d.cpp
  paper_sampler.cpp
  sampling_graph.cpp
  fast_sampler.cpp
  analysis.cpp
  sampler.cpp
  pipeline.cpp
  runner.cpp
  opencv_threads.cpp
  streaming_runner.cpp)
add_library(stipple::pipeline ALIAS stipple_pipeline)
target_link_libraries(stipple_pipeline
  PUBLIC stipple::types opencv_core
  PRIVATE opencv_imgproc opencv_calib3d opencv_ximgproc TBB::tbb Eigen3::Eigen spdlog::spdlog Threads::Threads)
stipple_set_warnings(stipple_pipeline)
# The batched loops (TensorBatch's eigenvalues, the normals' plane fits, edge lengths, points) vectorise only if sqrt need not set
# errno and a division may be evaluated before the select that discards it. Neither
# changes a result: nothing here reads errno or floating-point exception flags.
set_source_files_properties(classify.cpp normals.cpp poi_graph.cpp triangulate.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math")
