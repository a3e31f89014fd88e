#pragma once

// NUL-terminated contents of the files viewer_assets.cpp assembles in.
extern "C" const char lasernet_viewer_three_js[];
extern "C" const char lasernet_viewer_script[];
extern "C" const char lasernet_viewer_style[];
