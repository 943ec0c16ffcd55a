# Fails if any C++ source of ours differs from its clang-format output (.clang-format at ROOT).
file(GLOB_RECURSE _files
  ${ROOT}/include/*.hpp ${ROOT}/src/*.cpp ${ROOT}/src/*.hpp ${ROOT}/apps/*.cpp
  ${ROOT}/tests/*.cpp ${ROOT}/tests/*.hpp ${ROOT}/bench/*.cpp ${ROOT}/examples/*.cpp
  ${ROOT}/fuzz/*.cpp ${ROOT}/fuzz/*.hpp)
list(LENGTH _files _n)
execute_process(COMMAND ${CLANG_FORMAT} --dry-run --Werror --style=file ${_files}
  RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "clang-format differences (run: clang-format -i on these files):\n${err}")
endif()
message(STATUS "clang-format: ${_n} files clean")
