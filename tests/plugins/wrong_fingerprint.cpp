// A plugin whose build fingerprint (compiler, C++ ABI, LibTorch, SDK) is not the engine's.
#include "rle/plugin.hpp"

RLE_EXPORT const rle_manifest* rle_plugin_manifest(void) {
  static constexpr rle_manifest manifest{
      RLE_ABI_VERSION, "gcc-0;cxx11abi-0;torch-0.0;sdk-0.0.0", "wrong_fingerprint", "0.0.1", 0, nullptr};
  return &manifest;
}
