# The bundled robot: vrc-robotgen writes it into the build tree at build time, and the source
# data/ tree (scenes, scenarios) is copied beside it, so that build/share/vrc/ holds
#   robots/powercube6/{powercube6.urdf, meshes/*.stl, joint_limits.yaml, package.xml}
#   scenes/*.yaml, scenarios/*.yaml, README.md

add_library(vrc_robotgen_design powercube_design.cc)
target_include_directories(vrc_robotgen_design PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vrc_robotgen_design PUBLIC vrc::geometry vrc::common absl::status absl::strings)

add_executable(vrc-robotgen robotgen.cc)
target_link_libraries(vrc-robotgen PRIVATE vrc_robotgen_design)

set(VRC_SHARE_DIR ${CMAKE_BINARY_DIR}/share/vrc)
set(VRC_ROBOT_DIR ${VRC_SHARE_DIR}/robots/powercube6)
set(VRC_ROBOT_LINKS base_link link_1 link_2 link_3 link_4 link_5 link_6 tool)
set(VRC_ROBOT_OUTPUTS ${VRC_ROBOT_DIR}/powercube6.urdf ${VRC_ROBOT_DIR}/joint_limits.yaml
    ${VRC_ROBOT_DIR}/package.xml)
foreach(link ${VRC_ROBOT_LINKS})
  list(APPEND VRC_ROBOT_OUTPUTS ${VRC_ROBOT_DIR}/meshes/${link}.stl)
endforeach()
add_custom_command(
  OUTPUT ${VRC_ROBOT_OUTPUTS}
  COMMAND vrc-robotgen --out ${VRC_ROBOT_DIR} --quiet
  DEPENDS vrc-robotgen
  COMMENT "Generating the powercube6 robot in ${VRC_ROBOT_DIR}"
  VERBATIM)
add_custom_target(vrc_robot_data ALL DEPENDS ${VRC_ROBOT_OUTPUTS})

# data/ -> share/vrc/, file by file so that an edited scene is copied again.
set(VRC_DATA_SOURCE ${PROJECT_SOURCE_DIR}/data)
file(GLOB_RECURSE VRC_DATA_FILES CONFIGURE_DEPENDS RELATIVE ${VRC_DATA_SOURCE} ${VRC_DATA_SOURCE}/*)
set(VRC_DATA_OUTPUTS)
foreach(file ${VRC_DATA_FILES})
  add_custom_command(
    OUTPUT ${VRC_SHARE_DIR}/${file}
    COMMAND ${CMAKE_COMMAND} -E copy ${VRC_DATA_SOURCE}/${file} ${VRC_SHARE_DIR}/${file}
    DEPENDS ${VRC_DATA_SOURCE}/${file}
    COMMENT "Copying data/${file}"
    VERBATIM)
  list(APPEND VRC_DATA_OUTPUTS ${VRC_SHARE_DIR}/${file})
endforeach()
add_custom_target(vrc_data ALL DEPENDS ${VRC_DATA_OUTPUTS})

vrc_test(robotgen_test SRCS robotgen_test.cc DEPS vrc_robotgen_design vrc::scene)
add_dependencies(robotgen_test vrc_robot_data vrc_data)

# The generated URDF as vrc::model loads it (FK, limits, triangle counts, A and B).
vrc_test(powercube6_model_test SRCS powercube6_model_test.cc
         DEPS vrc_robotgen_design vrc::model vrc::scene vrc::testing)
add_dependencies(powercube6_model_test vrc_robot_data vrc_data)

# The collision checker on the generated meshes (mesh-pair witnesses, remembered self verdicts).
vrc_test(powercube6_collision_test SRCS powercube6_collision_test.cc
         DEPS vrc::collision vrc::model vrc::scene)
add_dependencies(powercube6_collision_test vrc_robot_data vrc_data)
