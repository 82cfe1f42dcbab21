# hand::core — one static library built from module folders. Each module is an object
# library that sees only the third-party headers it wraps, so that e.g. editing io never
# recompiles CGAL code, and CGAL/VTK never leak into public headers.
add_library(mrihand_core STATIC)
add_library(hand::core ALIAS mrihand_core)
target_include_directories(mrihand_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)
target_link_libraries(mrihand_core PUBLIC hand_blas_first Eigen3::Eigen Threads::Threads
  nlohmann_json::nlohmann_json)

configure_file(${PROJECT_SOURCE_DIR}/include/hand/core/config.h.in
               ${PROJECT_BINARY_DIR}/include/hand/core/config.h @ONLY)

# hand_module(NAME DEPS ...): lib/NAME/*.cpp as an object library linked into hand_core.
function(hand_module name)
  cmake_parse_arguments(M "" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp)
  add_library(hand_mod_${name} OBJECT ${srcs})
  target_include_directories(hand_mod_${name} PRIVATE
    ${PROJECT_SOURCE_DIR}/include ${PROJECT_BINARY_DIR}/include)
  target_link_libraries(hand_mod_${name} PRIVATE Eigen3::Eigen ${M_DEPS})
  hand_warnings(hand_mod_${name})
  target_sources(mrihand_core PRIVATE $<TARGET_OBJECTS:hand_mod_${name}>)
  target_link_libraries(mrihand_core PRIVATE ${M_DEPS})
endfunction()

hand_module(core DEPS nlohmann_json::nlohmann_json TBB::tbb)
hand_module(subject)
hand_module(cli DEPS nlohmann_json::nlohmann_json CLI11::CLI11)
hand_module(io DEPS nlohmann_json::nlohmann_json hand_nifti ZLIB::ZLIB OpenMeshCore
  PkgConfig::OIIO VTK::CommonCore VTK::CommonDataModel VTK::IOImage VTK::IOXML VTK::IOLegacy)
hand_module(rig DEPS nlohmann_json::nlohmann_json Ceres::ceres)
hand_module(mesh DEPS CGAL::CGAL TBB::tbb)
hand_module(seg DEPS TBB::tbb nlohmann_json::nlohmann_json hand_cholmod)
hand_module(tet DEPS hand_tetgen TBB::tbb nlohmann_json::nlohmann_json)
hand_module(phantom DEPS TBB::tbb nlohmann_json::nlohmann_json)
hand_module(reg DEPS PkgConfig::FLANN TBB::tbb nlohmann_json::nlohmann_json)
hand_module(sim DEPS TBB::tbb hand_cholmod nlohmann_json::nlohmann_json PkgConfig::FLANN)
hand_module(skin DEPS TBB::tbb nlohmann_json::nlohmann_json)
hand_module(view DEPS nlohmann_json::nlohmann_json PkgConfig::OIIO X11::X11
  VTK::CommonCore VTK::CommonDataModel VTK::CommonTransforms VTK::FiltersCore
  VTK::FiltersGeometry VTK::FiltersSources VTK::RenderingCore VTK::RenderingOpenGL2
  VTK::RenderingFreeType VTK::RenderingAnnotation VTK::InteractionStyle)
