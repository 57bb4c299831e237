# vita_vision: the face pieces the vision plugins, `vita face` and vita_bench share: face boxes
# on the bus and matching them to frames, the face detector (dlib's HOG, or face-api's SSD
# MobileNet v1 from vita_face_net, the library of face-api's networks in C++), the
# coachee tracker, dlib's 68-point shape predictor and head pose by solvePnP. A static library, linked into each plugin
# (every plugin stays one self-contained .so) and into the CLI and the tests.
find_package(OpenCV REQUIRED COMPONENTS core imgproc calib3d)
# Debian's dlib: headers in /usr/include/dlib, libdlib.so, and a dlib/config.h that turns on
# BLAS and LAPACK, so code compiled against the headers calls LAPACK itself. (dlib-1.pc puts
# its libraries among the link options, ahead of the objects, which fails with --as-needed.)
find_path(DLIB_INCLUDE_DIR dlib/image_processing/frontal_face_detector.h REQUIRED)
find_library(DLIB_LIBRARY dlib REQUIRED)
find_package(LAPACK REQUIRED)

# vita_vision_frames: the header-only cv::Mat <-> video message bridge (mat_frame.hpp), for the
# sensors, which need nothing else of this folder.
add_library(vita_vision_frames INTERFACE)
target_include_directories(vita_vision_frames INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(vita_vision_frames SYSTEM INTERFACE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(vita_vision_frames INTERFACE vita::sdk opencv_core)

file(GLOB vita_vision_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(vita_vision STATIC ${vita_vision_sources})
target_include_directories(vita_vision PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(vita_vision SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_compile_options(vita_vision PRIVATE ${VITA_WARNINGS})
target_include_directories(vita_vision SYSTEM PRIVATE ${DLIB_INCLUDE_DIR})
target_link_libraries(vita_vision PUBLIC vita::sdk ${OpenCV_LIBS} vita_face_net
                      PRIVATE ${DLIB_LIBRARY} ${LAPACK_LIBRARIES})
# Hidden symbols keep the copies inside several plugins from interposing on each other.
set_target_properties(vita_vision PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)

# vita_face_chain: the whole chain in process (detection, tracking, landmarks, pose, the
# expression net) and the crop that detector.face_expression cuts, for that plugin, `vita face`
# and vita_bench.
add_library(vita_face_chain STATIC chain/face_chain.cpp)
target_compile_options(vita_face_chain PRIVATE ${VITA_WARNINGS})
target_link_libraries(vita_face_chain PUBLIC vita_vision)
set_target_properties(vita_face_chain PROPERTIES
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON POSITION_INDEPENDENT_CODE ON)
