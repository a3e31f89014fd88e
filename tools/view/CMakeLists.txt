# The viewer page (its data, three.js and the viewer's script bundled in) as a library that
# lasernet-view and lasernet-eval --plots share; the assets are assembled into it with .incbin, so
# the tools need no file beside them and their pages work offline.
add_library(lasernet_viewer_page STATIC viewer_page.cpp viewer_assets.cpp)
target_include_directories(lasernet_viewer_page PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lasernet_viewer_page PUBLIC lasernet_detector PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(lasernet_viewer_page PRIVATE
  LASERNET_THREE_JS_PATH="${LASERNET_THREE_JS}"
  LASERNET_VIEWER_JS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/viewer.js"
  LASERNET_VIEWER_CSS_PATH="${CMAKE_CURRENT_SOURCE_DIR}/viewer.css")
set_source_files_properties(viewer_assets.cpp PROPERTIES OBJECT_DEPENDS
  "${LASERNET_THREE_JS};${CMAKE_CURRENT_SOURCE_DIR}/viewer.js;${CMAKE_CURRENT_SOURCE_DIR}/viewer.css")
add_executable(lasernet-view lasernet_view_main.cpp)
target_link_libraries(lasernet-view PRIVATE lasernet_viewer_page lasernet_detector nlohmann_json::nlohmann_json)
