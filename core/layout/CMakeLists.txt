add_library(socnav_layout layout.cc grid.cc outline.cc svg.cc map_server.cc procedural.cc areas.cc map_import.cc)
target_include_directories(socnav_layout PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_layout PUBLIC socnav_base socnav_geom nlohmann_json::nlohmann_json)
target_compile_definitions(socnav_layout PRIVATE SOCNAV_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# map_server PNG maps (PGM needs nothing).
find_package(PNG QUIET)
if(PNG_FOUND)
  target_link_libraries(socnav_layout PRIVATE PNG::PNG)
  target_compile_definitions(socnav_layout PRIVATE SOCNAV_HAVE_PNG=1)
endif()
socnav_test(layout_test SOURCES layout_test.cc LIBS socnav_layout)
socnav_test(map_server_test SOURCES map_server_test.cc LIBS socnav_layout)
socnav_test(procedural_test SOURCES procedural_test.cc LIBS socnav_layout)
socnav_test(map_import_test SOURCES map_import_test.cc LIBS socnav_layout)

# socnav-layouts check | svg OUTDIR: loads, summarises and draws the shipped layouts.
add_executable(socnav-layouts layouts_main.cc)
target_link_libraries(socnav-layouts PRIVATE socnav_layout)
