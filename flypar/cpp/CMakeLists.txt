# The compiled engine of flypar: a nanobind module on Pinocchio's C++ API.
# Built by scikit-build-core from the project's pyproject.toml. Pinocchio, Eigen and
# the URDF headers come from the cmeel wheels of the Python environment (`pin`,
# `cmeel-eigen`, `cmeel-urdfdom-headers`), so the module is compiled against the very
# Pinocchio it runs with. Without a C++ compiler nothing is built and flypar runs
# its Python reference engine only.
cmake_minimum_required(VERSION 3.18...3.31)
project(flypar_kernel LANGUAGES NONE)

include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
  message(WARNING "flypar: no C++ compiler found; the compiled engine is not built "
                  "(engine=\"python\" still works)")
  return()
endif()
enable_language(CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)

# The cmeel prefix of this interpreter's environment: Pinocchio's CMake config lives there.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -c
          "import cmeel, pathlib; print(pathlib.Path(cmeel.__path__[0]).parent / 'cmeel.prefix')"
  OUTPUT_VARIABLE FLYPAR_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE FLYPAR_CMEEL_STATUS)
if(NOT FLYPAR_CMEEL_STATUS EQUAL 0)
  message(FATAL_ERROR "flypar: the `cmeel` package (installed with `pin`) was not found")
endif()
list(APPEND CMAKE_PREFIX_PATH "${FLYPAR_CMEEL_PREFIX}")
find_package(pinocchio REQUIRED)

execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
find_package(nanobind CONFIG REQUIRED)

# NOMINSIZE: nanobind would otherwise optimise for size (-Os), three times slower here.
nanobind_add_module(
  _kernel NOMINSIZE
  bindings.cpp
  robot/model.cpp
  robot/dynamics.cpp
  control/cascade.cpp
  control/interaction.cpp
  world/plant.cpp
  sim/loop.cpp
  timing.cpp)
# Sources include each other by their path from here (robot/model.hpp, sim/loop.hpp, ...).
target_include_directories(_kernel PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(_kernel PRIVATE pinocchio::pinocchio)
target_compile_definitions(_kernel PRIVATE FLYPAR_PINOCCHIO_VERSION="${pinocchio_VERSION}")
# The module finds Pinocchio's shared libraries where the `pin` wheel installed them.

set_target_properties(_kernel PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib;${FLYPAR_CMEEL_PREFIX}/lib")
install(TARGETS _kernel LIBRARY DESTINATION flypar)
