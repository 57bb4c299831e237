# vita_face_net: face-api's networks in C++ on Eigen (the expression net, the SSD MobileNet v1
# and the tiny face detector), their convolutions and the circumplex of affect. A static
# library that detector.face_expression, vita_vision (detector.face's detectors), the tests
# and vita_bench link.
add_library(vita_face_net STATIC src/expression_net.cpp src/conv_ops.cpp src/ssd_mobilenet.cpp
            src/tiny_face_detector.cpp src/circumplex.cpp)
target_include_directories(vita_face_net PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(vita_face_net PUBLIC Eigen3::Eigen PRIVATE nlohmann_json::nlohmann_json)
target_compile_options(vita_face_net PRIVATE ${VITA_WARNINGS})
# Linked into a plugin, whose only exported symbol is the entry point.
set_target_properties(vita_face_net PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
# The AVX2+FMA and AVX-512 convolution kernels, chosen at run time on CPUs that have them. No
# ISA flag on any file: the kernels carry __attribute__((target(...))) on each function and
# use no Eigen, so no weak symbol compiled for AVX can replace a baseline one (conv_kernels.hpp).
# conv_kernels.cpp (baseline) picks them. tests/CMakeLists.txt checks every binary that links
# this library with tests/check_isa_confined.sh.
target_sources(vita_face_net PRIVATE src/conv_kernels.cpp)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(vita_face_net PRIVATE src/conv_kernels_avx2.cpp src/conv_kernels_avx512.cpp)
  target_compile_definitions(vita_face_net PRIVATE VITA_FACE_AVX2_KERNELS)
endif()
