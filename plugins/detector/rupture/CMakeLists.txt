# The live interaction-rupture detector: vita_rupture's windows, vita_seqnn's models.
vita_add_plugin(NAME detector.rupture SOURCES rupture.cpp LIBRARIES vita_rupture vita_seqnn)
