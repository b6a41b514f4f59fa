# The `quicksand` Python module: build/python/quicksand.cpython-*.so, imported with
# PYTHONPATH=build/python (docs/python.md).
pybind11_add_module(quicksand_python MODULE NO_EXTRAS module.cpp)  # NO_EXTRAS: no LTO, no strip
set_target_properties(quicksand_python PROPERTIES OUTPUT_NAME quicksand
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_link_libraries(quicksand_python PRIVATE quicksand_app)
