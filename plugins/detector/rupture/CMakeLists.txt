# The live interaction-rupture detector: vita_rupture's windows, vita_seqnn's models.
vita_add_plugin(NAME detector.rupture SOURCES rupture.cpp LIBRARIES vita_rupture vita_seqnn)

# The shipped model, trained on the synthetic set (model/README.md), is the plugin's data:
# share/vita/detector.rupture/ in the build tree and after `cmake --install` (Params::data_dir()).
vita_add_plugin_data(NAME detector.rupture TARGET ${VITA_LAST_PLUGIN_TARGET}
                     FILES ${CMAKE_CURRENT_SOURCE_DIR}/model/rupture-synthetic.vitaseqn)
