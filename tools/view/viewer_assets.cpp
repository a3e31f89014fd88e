// three.js, the viewer's script and its style sheet, as bytes of this object file (each followed by
// a NUL), so that a page can be written with nothing installed beside the tool.
#include "viewer_assets.h"

#define LASERNET_INCBIN(symbol, path)                                   \
  __asm__(".section .rodata\n.global " #symbol "\n.balign 16\n" #symbol \
          ":\n"                                                         \
          ".incbin \"" path "\"\n.byte 0\n.previous\n")

LASERNET_INCBIN(lasernet_viewer_three_js, LASERNET_THREE_JS_PATH);
LASERNET_INCBIN(lasernet_viewer_script, LASERNET_VIEWER_JS_PATH);
LASERNET_INCBIN(lasernet_viewer_style, LASERNET_VIEWER_CSS_PATH);
