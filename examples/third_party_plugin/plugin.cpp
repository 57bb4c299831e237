// example.word_counter's registration: the one source file with VITA_PLUGIN. The node itself
// is in word_counter.hpp, so that the unit test (test_word_counter.cpp) can use it too.
#include "word_counter.hpp"

VITA_PLUGIN(example::WordCounter)
