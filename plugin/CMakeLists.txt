# The shell's compiled OpenMM plugin, in the layout of OpenMM's own plugins (openmmexampleplugin,
# the Drude plugin):
#   openmmapi/        the API: ShellForce (one energy term: stretch, bend, core, wall_fixed,
#                     wall_moving or wca), ShellIntegrator (Langevin, counter-based noise), the kernel
#                     interfaces (ShellKernels.h), ShellForceImpl and the noise (internal/)
#   serialization/    the XML proxies of both (OmmCoreShellForce, OmmCoreShellIntegrator)
#   platforms/reference/  the kernels of the Reference and CPU platforms, their KernelFactory
#                     (registerKernelFactories) and the SpinPool their threads share
#   python/           the SWIG module (classes that are an openmm.Force and an openmm.Integrator)
#   */tests/          C++ tests, run by ctest (SHELLFORCE_BUILD_TESTS)
#
# Libraries, as OpenMM's plugins: libOmmCoreShell.so (API and serialization) in OpenMM's library
# directory, libOmmCoreShellReference.so (kernels) in its plugins directory, where `import openmm`
# loads every plugin, so that plain OpenMM reads a System holding a ShellForce.  For the openmm pip
# wheel those are site-packages/OpenMM.libs/lib and lib/plugins (where OpenMM's own openmm-cuda
# wheels put their plugins); for a conda environment $PREFIX/lib and $PREFIX/lib/plugins.  Built
# against the headers and libOpenMM.so of the openmm that the configuring Python imports (or
# -DOPENMM_DIR=...).
#
# Used from the repository's CMakeLists.txt (scikit-build-core), or standalone, with the tests:
#   cmake -S plugin -B build/plugin -DPython_EXECUTABLE=$PWD/.venv/bin/python -DSHELLFORCE_BUILD_TESTS=ON
#   cmake --build build/plugin -j2 && ctest --test-dir build/plugin --output-on-failure
# Where no C++ compiler, SWIG, Python headers or OpenMM is found, this warns and builds nothing (the
# package then runs with OpenMM's Custom forces), or stops with an error under -DSHELLFORCE_REQUIRED=ON.
cmake_minimum_required(VERSION 3.18...3.31)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
    project(OmmCoreShellPlugin LANGUAGES NONE)
endif()

set(SHELLFORCE_INSTALL_DIR "omm_coreshell/model" CACHE STRING "where the Python module is installed (relative to site-packages)")
option(SHELLFORCE_NATIVE "compile for this machine's CPU (-march=native)" OFF)
option(SHELLFORCE_BUILD_TESTS "build the C++ tests (ctest)" OFF)
option(SHELLFORCE_REQUIRED "stop with an error where the plugin cannot be built (CI)" OFF)

function(shellforce_skip reason)
    if(SHELLFORCE_REQUIRED)
        message(FATAL_ERROR "omm_coreshell: the compiled shell force cannot be built: ${reason} (SHELLFORCE_REQUIRED is ON)")
    endif()
    message(WARNING "omm_coreshell: the compiled shell force is not built (${reason}); the package "
                    "will use OpenMM's Custom forces, which run single-threaded on the CPU platform. "
                    "Install a C++ compiler and reinstall (pip install -e .) to build it.")
    # Recorded for the Python side: omm_coreshell.model.plugin reports the reason.
    file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/shellforce_build.py"
         "# Written by plugin/CMakeLists.txt: the compiled shell force was not built.\n"
         "OPENMM_VERSION = None\n"
         "SKIPPED = \"${reason}\"\n"
         "PLUGIN_LIBRARY = None\n")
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

# Where OpenMM is, and where its library and plugins directories are relative to the places this
# build installs into.  Prints: OPENMM_DIR; the library directory relative to site-packages (the
# openmm wheel) or "" ; the same relative to sys.prefix (conda) or ""; the library directory as seen
# from site-packages/omm_coreshell/model (the Python module's RPATH).
execute_process(
    COMMAND "${Python_EXECUTABLE}" -c [=[
import os, pathlib, sys
import openmm, openmm.version
lib = pathlib.Path(openmm.version.openmm_library_path).resolve()
site = pathlib.Path(openmm.__file__).resolve().parents[1]
prefix = pathlib.Path(sys.prefix).resolve()
def rel(p, base):
    try:
        return p.relative_to(base).as_posix()
    except ValueError:
        return ""
print(lib.parent)
print(rel(lib, site))
print(rel(lib, prefix))
print(os.path.relpath(lib, site / "omm_coreshell" / "model").replace(os.sep, "/"))
print(openmm.__version__)
]=]
    OUTPUT_VARIABLE _where OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _rc ERROR_QUIET)
if(NOT _rc EQUAL 0)
    shellforce_skip("openmm cannot be imported by ${Python_EXECUTABLE}")
    return()
endif()
string(REPLACE "\n" ";" _where "${_where}")
list(GET _where 0 _openmm_dir)
list(GET _where 1 OPENMM_LIB_IN_SITE)
list(GET _where 2 OPENMM_LIB_IN_PREFIX)
list(GET _where 3 OPENMM_LIB_FROM_MODULE)
list(GET _where 4 OPENMM_VERSION)
if(NOT OPENMM_DIR)
    set(OPENMM_DIR "${_openmm_dir}")
endif()
find_library(OPENMM_LIBRARY NAMES OpenMM PATHS "${OPENMM_DIR}/lib" NO_DEFAULT_PATH)
if(NOT OPENMM_LIBRARY OR NOT EXISTS "${OPENMM_DIR}/include/openmm/internal/ContextImpl.h"
   OR NOT EXISTS "${OPENMM_DIR}/include/openmm/reference/ReferencePlatform.h"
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

# The wheel's runtime requirement (pyproject.toml's dependencies) must name the OpenMM built against:
# an OpenMM plugin loads only with the OpenMM it was compiled against.  Refuse to build a wheel that
# would claim another.
if(SKBUILD AND EXISTS "${CMAKE_SOURCE_DIR}/pyproject.toml")
    file(READ "${CMAKE_SOURCE_DIR}/pyproject.toml" _pyproject)
    string(REGEX MATCH "dependencies = \\[[^]]*\"openmm==([0-9.]+)\"" _pin "${_pyproject}")
    if(NOT CMAKE_MATCH_1 STREQUAL OPENMM_VERSION)
        message(FATAL_ERROR "omm_coreshell: this build's OpenMM is ${OPENMM_VERSION}, but pyproject.toml's "
                            "dependencies pin openmm==${CMAKE_MATCH_1}: the wheel would require an OpenMM its "
                            "plugin does not load with.  Set both pins (build-system.requires and "
                            "dependencies) to openmm==${OPENMM_VERSION}, or build against openmm==${CMAKE_MATCH_1}.")
    endif()
endif()

# Install destinations.  Under scikit-build-core, relative destinations are inside site-packages
# and SKBUILD_DATA_DIR is the environment's prefix; standalone, they are under CMAKE_INSTALL_PREFIX.
if(SKBUILD AND OPENMM_LIB_IN_SITE)
    set(SHELLFORCE_LIB_DESTINATION "${OPENMM_LIB_IN_SITE}")
elseif(SKBUILD AND OPENMM_LIB_IN_PREFIX)
    set(SHELLFORCE_LIB_DESTINATION "${SKBUILD_DATA_DIR}/${OPENMM_LIB_IN_PREFIX}")
elseif(SKBUILD)
    shellforce_skip("OpenMM's library directory ${OPENMM_DIR}/lib is neither in site-packages nor in ${Python_EXECUTABLE}'s prefix")
    return()
else()
    set(SHELLFORCE_LIB_DESTINATION "lib")
endif()
message(STATUS "ShellForce: OpenMM ${OPENMM_VERSION} at ${OPENMM_DIR}; SWIG ${SWIG_EXECUTABLE}; "
               "libraries into ${SHELLFORCE_LIB_DESTINATION} and ${SHELLFORCE_LIB_DESTINATION}/plugins")

find_package(Threads REQUIRED)
set(_warnings -Wall -Wno-unused-function)

# libOmmCoreShell: the API and the serialization proxies (registered when it is loaded).
add_library(OmmCoreShell SHARED
    openmmapi/src/ShellForce.cpp openmmapi/src/ShellIntegrator.cpp
    serialization/src/ShellForceProxy.cpp serialization/src/ShellIntegratorProxy.cpp
    serialization/src/ShellSerializationProxyRegistration.cpp)
target_include_directories(OmmCoreShell PUBLIC openmmapi/include "${OPENMM_DIR}/include" PRIVATE serialization/include)
target_link_libraries(OmmCoreShell PUBLIC "${OPENMM_LIBRARY}")
target_compile_options(OmmCoreShell PRIVATE -O3 -fno-math-errno ${_warnings})
# Both libraries register nothing under another OpenMM than this one (internal/ShellVersion.h).
target_compile_definitions(OmmCoreShell PUBLIC "SHELLFORCE_OPENMM_VERSION=\"${OPENMM_VERSION}\"")

# libOmmCoreShellReference: the Reference and CPU kernels, a plugin (registerKernelFactories).
add_library(OmmCoreShellReference SHARED
    platforms/reference/src/ReferenceShellKernelFactory.cpp platforms/reference/src/ReferenceShellKernels.cpp
    platforms/reference/src/ReferenceShellWca.cpp platforms/reference/src/ReferenceShellIntegrator.cpp
    platforms/reference/src/SpinPool.cpp)
target_include_directories(OmmCoreShellReference PUBLIC platforms/reference/include PRIVATE platforms/reference/src)
target_link_libraries(OmmCoreShellReference PUBLIC OmmCoreShell Threads::Threads)
target_compile_options(OmmCoreShellReference PRIVATE -O3 -fno-math-errno ${_warnings})
if(SHELLFORCE_NATIVE)
    target_compile_options(OmmCoreShell PRIVATE -march=native)
    target_compile_options(OmmCoreShellReference PRIVATE -march=native)
endif()
# Installed: libOmmCoreShell beside libOpenMM, the plugin one level down (as OpenMM's own).
set_target_properties(OmmCoreShell PROPERTIES BUILD_RPATH "${OPENMM_DIR}/lib" INSTALL_RPATH "$ORIGIN")
set_target_properties(OmmCoreShellReference PROPERTIES
    BUILD_RPATH "${CMAKE_CURRENT_BINARY_DIR};${OPENMM_DIR}/lib" INSTALL_RPATH "$ORIGIN/..")

# The SWIG module.
set(_wrap "${CMAKE_CURRENT_BINARY_DIR}/shellforcePYTHON_wrap.cxx")
add_custom_command(
    OUTPUT "${_wrap}" "${CMAKE_CURRENT_BINARY_DIR}/shellforce.py"
    COMMAND "${SWIG_EXECUTABLE}" -python -c++ -o "${_wrap}" -outdir "${CMAKE_CURRENT_BINARY_DIR}"
            "-I${OPENMM_DIR}/include" "-I${CMAKE_CURRENT_SOURCE_DIR}/openmmapi/include"
            "${CMAKE_CURRENT_SOURCE_DIR}/python/shellforce.i"
    DEPENDS python/shellforce.i openmmapi/include/ShellForce.h openmmapi/include/ShellIntegrator.h
    COMMENT "SWIG: shellforce.i")
Python_add_library(_shellforce MODULE WITH_SOABI "${_wrap}")
target_link_libraries(_shellforce PRIVATE OmmCoreShell)
target_include_directories(_shellforce PRIVATE "${NUMPY_INCLUDE_DIR}")
target_compile_options(_shellforce PRIVATE -O2 -Wno-unused-function)
set_target_properties(_shellforce PROPERTIES
    BUILD_RPATH "${CMAKE_CURRENT_BINARY_DIR};${OPENMM_DIR}/lib"
    INSTALL_RPATH "$ORIGIN/${OPENMM_LIB_FROM_MODULE}")

# What the Python side checks before loading anything: the OpenMM it was built against and the
# plugin's file name (looked for in openmm.version.openmm_library_path/plugins).
file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/shellforce_build.py"
     "# Written by plugin/CMakeLists.txt when the compiled shell force was built.\n"
     "OPENMM_VERSION = \"${OPENMM_VERSION}\"\n"
     "SKIPPED = \"\"\n"
     "PLUGIN_LIBRARY = \"${CMAKE_SHARED_LIBRARY_PREFIX}OmmCoreShellReference${CMAKE_SHARED_LIBRARY_SUFFIX}\"\n")

install(TARGETS OmmCoreShell LIBRARY DESTINATION "${SHELLFORCE_LIB_DESTINATION}")
install(TARGETS OmmCoreShellReference LIBRARY DESTINATION "${SHELLFORCE_LIB_DESTINATION}/plugins")
install(TARGETS _shellforce LIBRARY DESTINATION "${SHELLFORCE_INSTALL_DIR}")
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/shellforce.py" "${CMAKE_CURRENT_BINARY_DIR}/shellforce_build.py"
        DESTINATION "${SHELLFORCE_INSTALL_DIR}")

if(SHELLFORCE_BUILD_TESTS)
    enable_testing()
    # Each Test*.cpp of a tests folder is one program; the CPU platform is loaded from OpenMM's
    # plugins directory by the tests themselves.
    foreach(_dir serialization/tests platforms/reference/tests)
        file(GLOB _tests "${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/Test*.cpp")
        foreach(_src ${_tests})
            get_filename_component(_name "${_src}" NAME_WE)
            add_executable(${_name} "${_src}")
            target_link_libraries(${_name} PRIVATE OmmCoreShellReference)
            target_compile_definitions(${_name} PRIVATE "OPENMM_PLUGIN_DIR=\"${OPENMM_DIR}/lib/plugins\"")
            target_compile_options(${_name} PRIVATE -O2 ${_warnings})
            set_target_properties(${_name} PROPERTIES BUILD_RPATH "${CMAKE_CURRENT_BINARY_DIR};${OPENMM_DIR}/lib")
            add_test(NAME ${_name} COMMAND ${_name})
        endforeach()
    endforeach()
endif()
