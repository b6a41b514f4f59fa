# Every HDF5 file quicksand writes: checkpoints (docs/checkpoint-format.md), and the
# result files series.h5 and sample.h5 (docs/analysis.md) over a small helper layer.
add_library(quicksand_checkpoint STATIC checkpoint.cpp config.cpp h5io.cpp results.cpp xdmf.cpp dump.cpp)
target_include_directories(quicksand_checkpoint SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_include_directories(quicksand_checkpoint SYSTEM PRIVATE ${TOML11_INCLUDE})
target_compile_definitions(quicksand_checkpoint PUBLIC ${HDF5_DEFINITIONS})
target_link_libraries(quicksand_checkpoint PUBLIC quicksand_measures quicksand_engine ${HDF5_LIBRARIES})
