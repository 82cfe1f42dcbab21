# Warnings for our own code only (third-party headers are included as SYSTEM).
function(hand_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wno-unused-parameter)
endfunction()

# hand_add_tool(NAME): apps/NAME/main.cpp -> executable NAME linked to hand::core.
function(hand_add_tool name)
  add_executable(${name} ${CMAKE_CURRENT_SOURCE_DIR}/${name}/main.cpp)
  target_link_libraries(${name} PRIVATE hand::core CLI11::CLI11 nlohmann_json::nlohmann_json TBB::tbb)
  hand_warnings(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  install(TARGETS ${name} RUNTIME DESTINATION bin)
endfunction()
