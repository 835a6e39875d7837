# The shell's compiled force (ShellForce): a C++ library with its XML serialization proxy, and a
# SWIG Python module whose class is an openmm.Force.  Built against the headers and libOpenMM.so
# of the openmm pip wheel that the configuring Python imports (or -DOPENMM_DIR=...).
#
# Used from the repository's CMakeLists.txt (scikit-build-core), or standalone:
#   cmake -S plugin -B /tmp/plugin-build -DPython_EXECUTABLE=$PWD/.venv/bin/python && cmake --build /tmp/plugin-build
# Where no C++ compiler, SWIG, Python headers or OpenMM is found, this warns and builds nothing:
# the package then runs with OpenMM's Custom forces.
cmake_minimum_required(VERSION 3.18...3.31)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
    project(ShellForce LANGUAGES NONE)
endif()

set(SHELLFORCE_INSTALL_DIR "omm_coreshell/model" CACHE STRING "where the library and the Python module are installed")
option(SHELLFORCE_NATIVE "compile for this machine's CPU (-march=native)" OFF)

function(shellforce_skip reason)
    message(WARNING "omm_coreshell: the compiled shell force is not built (${reason}); the package "
                    "will use OpenMM's Custom forces, which run single-threaded on the CPU platform. "
                    "Install a C++ compiler and reinstall (pip install -e .) to build it.")
    # Recorded for the Python side: omm_coreshell.model.plugin reports the reason.
    file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/shellforce_build.py"
         "# Written by plugin/CMakeLists.txt: the compiled shell force was not built.\n"
         "OPENMM_VERSION = None\n"
         "SKIPPED = \"${reason}\"\n")
    install(FILES "${CMAKE_CURRENT_BINARY_DIR}/shellforce_build.py" DESTINATION "${SHELLFORCE_INSTALL_DIR}")
endfunction()

include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
    shellforce_skip("no C++ compiler found")
    return()
endif()
enable_language(CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python COMPONENTS Interpreter Development.Module)
if(NOT Python_FOUND)
    shellforce_skip("no Python development headers found")
    return()
endif()

if(NOT OPENMM_DIR)
    execute_process(
        COMMAND "${Python_EXECUTABLE}" -c
            "import openmm, pathlib, sys; p = pathlib.Path(openmm.__file__).resolve().parents[1] / 'OpenMM.libs'; print(p if p.is_dir() else sys.prefix)"
        OUTPUT_VARIABLE OPENMM_DIR OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc ERROR_QUIET)
    if(NOT _rc EQUAL 0)
        shellforce_skip("openmm cannot be imported by ${Python_EXECUTABLE}")
        return()
    endif()
endif()
execute_process(
    COMMAND "${Python_EXECUTABLE}" -c "import openmm; print(openmm.__version__)"
    OUTPUT_VARIABLE OPENMM_VERSION OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc ERROR_QUIET)
if(NOT _rc EQUAL 0)
    set(OPENMM_VERSION "unknown")
endif()
find_library(OPENMM_LIBRARY NAMES OpenMM PATHS "${OPENMM_DIR}/lib" NO_DEFAULT_PATH)
if(NOT OPENMM_LIBRARY OR NOT EXISTS "${OPENMM_DIR}/include/openmm/internal/CustomCPPForceImpl.h"
   OR NOT EXISTS "${OPENMM_DIR}/include/swig/OpenMMSwigHeaders.i")
    shellforce_skip("no OpenMM headers, library or SWIG files under ${OPENMM_DIR}")
    return()
endif()

execute_process(
    COMMAND "${Python_EXECUTABLE}" -c "import numpy; print(numpy.get_include())"
    OUTPUT_VARIABLE NUMPY_INCLUDE_DIR OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc ERROR_QUIET)
if(NOT _rc EQUAL 0)
    shellforce_skip("numpy cannot be imported by ${Python_EXECUTABLE}")
    return()
endif()

find_program(SWIG_EXECUTABLE NAMES swig swig4.0)
if(NOT SWIG_EXECUTABLE)
    shellforce_skip("SWIG not found")
    return()
endif()
message(STATUS "ShellForce: OpenMM ${OPENMM_VERSION} at ${OPENMM_DIR}; SWIG ${SWIG_EXECUTABLE}")

# The C++ library: the Force, its CustomCPPForceImpl and the serialization proxy.
add_library(ShellForce SHARED src/ShellForce.cpp src/ShellForceWca.cpp src/ShellForceProxy.cpp src/ShellIntegrator.cpp src/SpinPool.cpp)
target_include_directories(ShellForce PUBLIC include "${OPENMM_DIR}/include" PRIVATE src)
find_package(Threads REQUIRED)
target_link_libraries(ShellForce PUBLIC "${OPENMM_LIBRARY}" Threads::Threads)
target_compile_options(ShellForce PRIVATE -O3 -fno-math-errno -Wall -Wno-unused-function)
if(SHELLFORCE_NATIVE)
    target_compile_options(ShellForce PRIVATE -march=native)
endif()
# Installed beside the Python module in site-packages/omm_coreshell/model/; the wheel's libOpenMM.so
# is in site-packages/OpenMM.libs/lib (and is loaded anyway by `import openmm`, which
# omm_coreshell.model.plugin does first).  The build environment's path is not recorded: pip
# removes it after the build.
set_target_properties(ShellForce PROPERTIES
    BUILD_RPATH "${OPENMM_DIR}/lib"
    INSTALL_RPATH "$ORIGIN/../../OpenMM.libs/lib")

# The SWIG module.
set(_wrap "${CMAKE_CURRENT_BINARY_DIR}/shellforcePYTHON_wrap.cxx")
add_custom_command(
    OUTPUT "${_wrap}" "${CMAKE_CURRENT_BINARY_DIR}/shellforce.py"
    COMMAND "${SWIG_EXECUTABLE}" -python -c++ -o "${_wrap}" -outdir "${CMAKE_CURRENT_BINARY_DIR}"
            "-I${OPENMM_DIR}/include" "-I${CMAKE_CURRENT_SOURCE_DIR}/include"
            "${CMAKE_CURRENT_SOURCE_DIR}/python/shellforce.i"
    DEPENDS python/shellforce.i include/ShellForce.h include/ShellIntegrator.h
    COMMENT "SWIG: shellforce.i")
Python_add_library(_shellforce MODULE WITH_SOABI "${_wrap}")
target_link_libraries(_shellforce PRIVATE ShellForce)
target_include_directories(_shellforce PRIVATE "${NUMPY_INCLUDE_DIR}")
target_compile_definitions(_shellforce PRIVATE "SHELLFORCE_OPENMM_VERSION=\"${OPENMM_VERSION}\"")
target_compile_options(_shellforce PRIVATE -O2 -Wno-unused-function)
set_target_properties(_shellforce PROPERTIES
    BUILD_RPATH "${CMAKE_CURRENT_BINARY_DIR};${OPENMM_DIR}/lib"
    INSTALL_RPATH "$ORIGIN;$ORIGIN/../../OpenMM.libs/lib")

# The version compiled against, readable without loading the extension.
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/shellforce_build.py"
     "# Written by plugin/CMakeLists.txt when the compiled shell force was built.\n"
     "OPENMM_VERSION = \"${OPENMM_VERSION}\"\n"
     "SKIPPED = \"\"\n")

install(TARGETS ShellForce _shellforce LIBRARY DESTINATION "${SHELLFORCE_INSTALL_DIR}")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/shellforce.py" "${CMAKE_CURRENT_BINARY_DIR}/shellforce_build.py"
        DESTINATION "${SHELLFORCE_INSTALL_DIR}")
