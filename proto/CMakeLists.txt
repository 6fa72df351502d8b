# vrc::proto: the generated Protobuf and gRPC code of proto/vrc/v1 and of grpc.health.v1 (for
# health clients). Only internal/rpc, cmd/ and tests link it: the core libraries know nothing of
# the network.
# vrc::reflection_client_proto: grpc.reflection.v1alpha (the version Debian's gRPC 1.51 serves)
# for test clients only. A server links gRPC::grpc++_reflection, which carries its own copy of
# these descriptors; linking both into one binary aborts at start-up (file already in the pool).
set(VRC_PROTOS vrc/v1/common.proto vrc/v1/collision.proto vrc/v1/planner.proto
               vrc/v1/machinebox.proto)
set(VRC_GRPC_PROTO_DIR /usr/share/grpc-proto CACHE PATH "Debian grpc-proto's proto root")

set(gen_dir ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${gen_dir})
set(gen_srcs)
# vrc_protoc(ROOT PROTO): runs protoc with the C++ and gRPC generators on ROOT/PROTO.
function(vrc_protoc root proto)
  string(REGEX REPLACE "\\.proto$" "" stem ${proto})
  set(outs ${gen_dir}/${stem}.pb.cc ${gen_dir}/${stem}.pb.h
           ${gen_dir}/${stem}.grpc.pb.cc ${gen_dir}/${stem}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outs}
    COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
            --proto_path=${VRC_GRPC_PROTO_DIR} --cpp_out=${gen_dir} --grpc_out=${gen_dir}
            --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin> ${root}/${proto}
    DEPENDS ${root}/${proto} ${VRC_PROTOS_ABS}
    COMMENT "protoc ${proto}" VERBATIM)
  set(gen_srcs ${gen_srcs} ${gen_dir}/${stem}.pb.cc ${gen_dir}/${stem}.grpc.pb.cc PARENT_SCOPE)
endfunction()

set(VRC_PROTOS_ABS)
foreach(p ${VRC_PROTOS})
  list(APPEND VRC_PROTOS_ABS ${CMAKE_CURRENT_SOURCE_DIR}/${p})
endforeach()
foreach(p ${VRC_PROTOS})
  vrc_protoc(${CMAKE_CURRENT_SOURCE_DIR} ${p})
endforeach()
vrc_protoc(${VRC_GRPC_PROTO_DIR} grpc/health/v1/health.proto)

add_library(vrc_proto ${gen_srcs})
add_library(vrc::proto ALIAS vrc_proto)
# Generated code is not ours to keep warnings-clean.
target_compile_options(vrc_proto PRIVATE -w)
target_include_directories(vrc_proto SYSTEM PUBLIC ${gen_dir})
target_link_libraries(vrc_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)

set(gen_srcs)
vrc_protoc(${VRC_GRPC_PROTO_DIR} grpc/reflection/v1alpha/reflection.proto)
add_library(vrc_reflection_client_proto ${gen_srcs})
add_library(vrc::reflection_client_proto ALIAS vrc_reflection_client_proto)
target_compile_options(vrc_reflection_client_proto PRIVATE -w)
target_include_directories(vrc_reflection_client_proto SYSTEM PUBLIC ${gen_dir})
target_link_libraries(vrc_reflection_client_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
