# Built by scikit-build-core (pip install .): the compiled OpenMM plugin of plugin/ (see its
# CMakeLists.txt): libOmmCoreShell and libOmmCoreShellReference into OpenMM's library and plugins
# directories, the SWIG module into omm_coreshell/model/.  Without a C++ compiler or SWIG,
# plugin/CMakeLists.txt warns and builds nothing, and the package installs without it (it then runs
# with OpenMM's Custom forces).
cmake_minimum_required(VERSION 3.18...3.31)
project(omm_coreshell LANGUAGES NONE)
add_subdirectory(plugin)

# The shipped scenes (omm_coreshell.model.shipped): the repository's systems/ is their source; the
# wheel, and the editable install, carry them as omm_coreshell/systems/.
install(DIRECTORY systems/ DESTINATION omm_coreshell/systems FILES_MATCHING PATTERN "*.toml")
