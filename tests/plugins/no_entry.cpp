// A shared library without the rle entry point.
extern "C" __attribute__((visibility("default"))) int not_an_rle_plugin(void) { return 42; }
