find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

file(GLOB _nidmpc_binding_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
python_add_library(_core MODULE ${_nidmpc_binding_sources} WITH_SOABI)
target_link_libraries(_core PRIVATE nidmpc::nidmpc pybind11::headers)
target_compile_definitions(_core PRIVATE NIDMPC_VERSION_INFO="${PROJECT_VERSION}")
target_compile_options(_core PRIVATE -Wall -Wextra)
set_target_properties(_core PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

if(DEFINED SKBUILD)
  install(TARGETS _core LIBRARY DESTINATION nidmpc COMPONENT python)
  # The C ABI of compiled problems, which nidmpc.symbolic compiles generated code against.
  install(FILES ${PROJECT_SOURCE_DIR}/cpp/include/nidmpc/c_problem.h
          DESTINATION nidmpc/include/nidmpc COMPONENT python)
else()
  # Developer builds drop the module beside the sources so that PYTHONPATH=python works.
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_SOURCE_DIR}/python/nidmpc)
endif()
