# One library per module; dependencies point downwards in this list.
foreach(module base geom layout plan ped sim env rl eval baselines)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
