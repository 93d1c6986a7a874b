# Generate the exact moment propagator of the Dubins car with treeringc, build a small C program on it.
#   cmake -S . -B build -G Ninja && cmake --build build && build/car
# The custom command reruns when the spec (or a --templates file) changes, as the depfile treeringc writes
# says; treeringc rewrites dubins.c / dubins.h only when their content changes, so a touched spec or an
# edited comment recompiles nothing. DEPFILE needs CMake >= 3.20 with Makefile generators (3.7 with Ninja).
cmake_minimum_required(VERSION 3.20)
project(dubins_moments LANGUAGES C)

set(TREERINGC treeringc CACHE STRING "The treeringc command (a ;-list such as python3;-m;treeringc.cli works)")
set(DUBINS_SPEC "${CMAKE_CURRENT_SOURCE_DIR}/../../specs/dubins.yaml" CACHE FILEPATH "The car's spec")
set(GENERATED "${CMAKE_CURRENT_BINARY_DIR}/generated")

# The depfile names only the first OUTPUT as its target (--depfile-target): Ninja requires the depfile's first
# target to be the command's first output, and CMake's Makefile generators would otherwise make the second
# output depend on the spec directly and `touch` it after every rerun, recompiling it for nothing.
add_custom_command(
  OUTPUT "${GENERATED}/dubins.h" "${GENERATED}/dubins.c"
  COMMAND ${TREERINGC} compile "${DUBINS_SPEC}" --lang c -o "${GENERATED}"
          --depfile "${GENERATED}/dubins.d" --depfile-target "${GENERATED}/dubins.h"
  DEPENDS "${DUBINS_SPEC}"
  DEPFILE "${GENERATED}/dubins.d"
  COMMENT "treeringc: moment propagator of ${DUBINS_SPEC}"
  VERBATIM)

add_executable(car car.c "${GENERATED}/dubins.c")
target_include_directories(car PRIVATE "${GENERATED}")
set_target_properties(car PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(car PRIVATE -Wall -Wextra -Werror -pedantic)
endif()
target_link_libraries(car PRIVATE m)
