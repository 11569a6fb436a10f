add_library(socnav_geom geom.cc)
target_include_directories(socnav_geom PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_geom PUBLIC Eigen3::Eigen)
socnav_test(geom_test SOURCES geom_test.cc LIBS socnav_geom)
