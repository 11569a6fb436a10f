# One library per module; dependencies point downwards in this list.
# SOCNAV_ONLY (a list of module names) limits the build to those modules, for work on one part.
foreach(module base geom layout plan ped sim env rl eval baselines)
  if(SOCNAV_ONLY AND NOT module IN_LIST SOCNAV_ONLY)
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
