cmake_minimum_required(VERSION 3.18)
project(voxmocap LANGUAGES CXX)

option(VOXMOCAP_BUILD_PYTHON "Build the voxmocap._core Python extension" ON)
option(VOXMOCAP_BUILD_BENCH "Build the C++ benchmark executable (bench/)" OFF)
option(VOXMOCAP_BUILD_TESTS "Build the C++ unit tests (cpp/tests/)" OFF)
option(VOXMOCAP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Eigen comes from the cmeel-eigen wheel: its CMake config lives under
# <site-packages>/cmeel.prefix, so search that suffix of every prefix we were given.
set(_voxmocap_prefixes ${CMAKE_PREFIX_PATH})
foreach(_p IN LISTS _voxmocap_prefixes)
  list(APPEND CMAKE_PREFIX_PATH "${_p}/cmeel.prefix")
endforeach()
find_package(Python COMPONENTS Interpreter Development.Module QUIET)
if(Python_FOUND)
  # Outside pip (bench, sanitizer builds) ask the interpreter where cmeel put Eigen.
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
            "import sys, os; print(';'.join(os.path.join(p, 'cmeel.prefix') for p in sys.path if p))"
    OUTPUT_VARIABLE _voxmocap_cmeel OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  list(APPEND CMAKE_PREFIX_PATH ${_voxmocap_cmeel})
endif()
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)

set(VOXMOCAP_WARNINGS -Wall -Wextra)
set(VOXMOCAP_SANITIZER_FLAGS)
if(VOXMOCAP_SANITIZE)
  set(VOXMOCAP_SANITIZER_FLAGS -fsanitize=address,undefined -fno-omit-frame-pointer)
endif()

# The C++ core: no Python in here (cpp/include/voxmocap is the public C++ API).
file(GLOB VOXMOCAP_CORE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/src/*.cpp")
add_library(voxmocap_core STATIC ${VOXMOCAP_CORE_SOURCES})
target_include_directories(voxmocap_core PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/cpp/include")
target_link_libraries(voxmocap_core PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX)
target_compile_options(voxmocap_core PRIVATE ${VOXMOCAP_WARNINGS} PUBLIC ${VOXMOCAP_SANITIZER_FLAGS})
target_link_options(voxmocap_core PUBLIC ${VOXMOCAP_SANITIZER_FLAGS})
target_compile_definitions(voxmocap_core PUBLIC EIGEN_MPL2_ONLY)

if(VOXMOCAP_BUILD_PYTHON)
  find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 CONFIG REQUIRED)
  file(GLOB VOXMOCAP_BINDING_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/bindings/*.cpp")
  pybind11_add_module(_core ${VOXMOCAP_BINDING_SOURCES})
  target_link_libraries(_core PRIVATE voxmocap_core)
  target_compile_options(_core PRIVATE ${VOXMOCAP_WARNINGS})
  if(SKBUILD)
    install(TARGETS _core LIBRARY DESTINATION voxmocap)
  else()
    # Developer build: drop the extension next to the Python sources so that
    # PYTHONPATH=python imports it (tools/dev-build.sh).
    set(VOXMOCAP_DEV_OUTPUT_DIR "${CMAKE_CURRENT_SOURCE_DIR}/python/voxmocap" CACHE PATH
        "Where a build outside pip puts the extension")
    set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${VOXMOCAP_DEV_OUTPUT_DIR}")
  endif()
endif()

if(VOXMOCAP_BUILD_BENCH)
  file(GLOB VOXMOCAP_BENCH_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp")
  add_executable(voxmocap_bench ${VOXMOCAP_BENCH_SOURCES})
  target_link_libraries(voxmocap_bench PRIVATE voxmocap_core)
  target_compile_options(voxmocap_bench PRIVATE ${VOXMOCAP_WARNINGS})
endif()

if(VOXMOCAP_BUILD_TESTS)
  file(GLOB VOXMOCAP_CPP_TESTS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cpp/tests/*.cpp")
  if(VOXMOCAP_CPP_TESTS)
    add_executable(voxmocap_cpp_tests ${VOXMOCAP_CPP_TESTS})
    target_link_libraries(voxmocap_cpp_tests PRIVATE voxmocap_core)
    target_compile_options(voxmocap_cpp_tests PRIVATE ${VOXMOCAP_WARNINGS})
  endif()
endif()
