add_library(socnav_sim sim.cc)
target_include_directories(socnav_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_sim PUBLIC socnav_layout PRIVATE box2d::box2d)
socnav_test(sim_test SOURCES sim_test.cc LIBS socnav_sim)
