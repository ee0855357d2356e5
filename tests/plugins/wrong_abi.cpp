// A plugin built for another plugin ABI: the engine must reject it before reading further.
#include "rle/plugin.hpp"

RLE_EXPORT const rle_manifest* rle_plugin_manifest(void) {
  static constexpr rle_manifest manifest{999u, RLE_BUILD_FINGERPRINT, "wrong_abi", "0.0.1", 0, nullptr};
  return &manifest;
}
