# Every third-party dependency of mrihand, found the way that works on Debian 12.
# Each becomes one imported target; modules link only what their .cpp files include.
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)

# OpenMesh: its own config; CGAL ships a FindOpenMesh.cmake that would shadow it.
find_package(OpenMesh CONFIG REQUIRED)
if(NOT TARGET OpenMeshCore)
  message(FATAL_ERROR "OpenMesh config found but target OpenMeshCore missing")
endif()

# OpenImageIO: the CMake config on Debian 12 is broken, pkg-config works.
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
# FLANN: the cpp bindings are header-only; pkg-config gives include dirs and lz4.
pkg_check_modules(FLANN REQUIRED IMPORTED_TARGET flann)

find_package(VTK 9 REQUIRED COMPONENTS
  CommonCore CommonDataModel IOImage IOXML IOLegacy
  # hview's offscreen pictures (lib/view)
  CommonTransforms FiltersCore FiltersGeometry FiltersSources InteractionStyle
  RenderingCore RenderingOpenGL2 RenderingFreeType RenderingAnnotation)
# X11: lib/view checks that a display opens before VTK would abort the process.
find_package(X11 REQUIRED)

find_package(Ceres 2 REQUIRED)
find_package(CGAL 5.4 REQUIRED)

# NIfTI reference library (nifti1_io + znzlib): the packaged CMake config references
# libraries of other Debian packages, so find the two we use directly.
find_path(NIFTI_INCLUDE_DIR nifti1_io.h PATH_SUFFIXES nifti REQUIRED)
find_library(NIFTI_IO_LIBRARY niftiio REQUIRED)
find_library(NIFTI_ZNZ_LIBRARY znz REQUIRED)
add_library(hand_nifti INTERFACE)
target_include_directories(hand_nifti SYSTEM INTERFACE ${NIFTI_INCLUDE_DIR})
target_link_libraries(hand_nifti INTERFACE ${NIFTI_IO_LIBRARY} ${NIFTI_ZNZ_LIBRARY} ZLIB::ZLIB m)

# TetGen 1.5 as a library: link libtet and define TETLIBRARY before including tetgen.h.
find_path(TETGEN_INCLUDE_DIR tetgen.h REQUIRED)
find_library(TETGEN_LIBRARY tet REQUIRED)
add_library(hand_tetgen INTERFACE)
target_include_directories(hand_tetgen SYSTEM INTERFACE ${TETGEN_INCLUDE_DIR})
target_compile_definitions(hand_tetgen INTERFACE TETLIBRARY)
target_link_libraries(hand_tetgen INTERFACE ${TETGEN_LIBRARY})

# SuiteSparse CHOLMOD: headers in /usr/include/suitesparse.
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(SUITESPARSE_CONFIG_LIBRARY suitesparseconfig REQUIRED)
add_library(hand_cholmod INTERFACE)
target_include_directories(hand_cholmod SYSTEM INTERFACE ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(hand_cholmod INTERFACE ${CHOLMOD_LIBRARY} ${SUITESPARSE_CONFIG_LIBRARY})

# libblas.so.3 first among a program's libraries (hand::core links this before anything
# else): Ceres' exported target names ATLAS's libf77blas.so.3, which then comes before the
# libblas.so.3 that CHOLMOD needs, so that CHOLMOD's dgemm_/dsyrk_/dtrsm_ bind to ATLAS at run
# time whatever the libblas.so.3 alternative is. With OpenBLAS (2 threads) as that alternative
# the factorizations of bench sim-hand-pip30 take half the time.
add_library(hand_blas_first INTERFACE)
target_link_libraries(hand_blas_first INTERFACE "-Wl,--push-state,--no-as-needed,-lblas,--pop-state")

if(HAND_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
