# Shared by the packaging drivers (cmake -P scripts).
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE _rc OUTPUT_VARIABLE _out ERROR_VARIABLE _err)
  message(STATUS "$ ${ARGN}\n${_out}${_err}")
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "command failed (${_rc}): ${ARGN}\n${_out}\n${_err}")
  endif()
  set(RUN_OUTPUT "${_out}${_err}" PARENT_SCOPE)
endfunction()

# Installs the build tree's headers and CMake package into prefix.
function(install_nidmpc prefix)
  file(REMOVE_RECURSE ${prefix})
  run(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix} --component dev)
  run(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix} --component Unspecified)
endfunction()

# The value of a CMakeCache.txt entry of build directory dir.
function(cache_value dir name out)
  file(STRINGS ${dir}/CMakeCache.txt _line REGEX "^${name}:[A-Z]+=")
  string(REGEX REPLACE "^${name}:[A-Z]+=" "" _value "${_line}")
  set(${out} "${_value}" PARENT_SCOPE)
endfunction()
