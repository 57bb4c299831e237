# Debian's libpocketsphinx-dev and libsphinxbase-dev; the model comes from pocketsphinx-en-us.
# Found by hand: their pkg-config files name include directories (/usr/include/sphinxbase) that
# the Debian packages do not ship, which CMake's imported pkg-config targets refuse.
find_path(POCKETSPHINX_INCLUDE_DIR pocketsphinx.h PATH_SUFFIXES pocketsphinx REQUIRED)
find_path(SPHINXBASE_INCLUDE_DIR sphinxbase/cmd_ln.h REQUIRED)
find_library(POCKETSPHINX_LIBRARY pocketsphinx REQUIRED)
find_library(SPHINXBASE_LIBRARY sphinxbase REQUIRED)
vita_add_plugin(NAME detector.stt_pocketsphinx SOURCES stt_pocketsphinx.cpp
                LIBRARIES vita_audio ${POCKETSPHINX_LIBRARY} ${SPHINXBASE_LIBRARY})
target_include_directories(${VITA_LAST_PLUGIN_TARGET} SYSTEM PRIVATE ${POCKETSPHINX_INCLUDE_DIR} ${SPHINXBASE_INCLUDE_DIR})
