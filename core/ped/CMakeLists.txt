add_library(socnav_ped_orca orca.cc)
# -O3 (the project builds -O2): 3-4 % less ORCA time per agent in bench_orca, the same velocities bit for bit
# (no fast-math, no FMA on the baseline x86-64: GCC's -O3 vectorises only what keeps the arithmetic).
set_source_files_properties(orca.cc PROPERTIES COMPILE_OPTIONS -O3)
target_link_libraries(socnav_ped_orca PUBLIC socnav_geom socnav_base)
socnav_test(orca_test SOURCES orca_test.cc LIBS socnav_ped_orca)

# Pedestrian routing (geodesic fields to the layout's end areas) and the crowd that walks them.
add_library(socnav_ped_router router.cc crowd.cc)
target_link_libraries(socnav_ped_router PUBLIC socnav_layout socnav_ped_orca PRIVATE socnav_plan)
socnav_test(crowd_test SOURCES crowd_test.cc LIBS socnav_ped_router)

# The obstacle index against the full scan of edges, on every shipped layout.
socnav_test(orca_index_test SOURCES orca_index_test.cc LIBS socnav_ped_orca socnav_layout)

# The router's remembered carrot walks against walking every time.
socnav_test(router_memo_test SOURCES router_memo_test.cc LIBS socnav_ped_router)
