// Exports a symbol, just not the one a VITA host looks for.
extern "C" __attribute__((visibility("default"))) int some_other_library_function(int x) { return x * 2; }
