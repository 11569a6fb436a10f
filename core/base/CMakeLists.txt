add_library(socnav_base json_util.cc)
target_include_directories(socnav_base PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(socnav_base PUBLIC nlohmann_json::nlohmann_json)
socnav_test(json_util_test SOURCES json_util_test.cc LIBS socnav_base)
