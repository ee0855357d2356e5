#include "runtime/block_cache.hpp"

#include <c10/core/Allocator.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <mutex>
#include <new>
#include <unordered_map>
#include <vector>

namespace rle::engine {
namespace {

// Each block starts with a header of one alignment unit holding its size and a tag, so that the
// deleter, given the data pointer alone (LibTorch's raw interface), knows where to file it, and
// passes a block it did not allocate (a raw allocation made before the install) to the allocator
// that did.
constexpr std::size_t alignment = 64;                   // as c10's CPU allocator
constexpr std::size_t largest = 64 << 20;               // larger blocks go back to malloc at once
constexpr std::size_t bound = std::size_t{1} << 30;     // what the cache may hold, headers included
constexpr std::size_t tag_key = 0x726c65626c6f636bULL;  // "rleblock"

struct Header {
  std::size_t size, tag;
};
static_assert(sizeof(Header) <= alignment);

struct Cache {
  std::mutex mutex;
  std::unordered_map<std::size_t, std::vector<void*>> free;  // data pointers by block size
  std::size_t bytes = 0;
  c10::Allocator* previous = nullptr;  // the allocator before the install
};

// Never destroyed: tensors outlive static destructors.
Cache& cache() {
  static auto* c = new Cache;
  return *c;
}

Header& header(void* data) { return *reinterpret_cast<Header*>(static_cast<char*>(data) - alignment); }

void release(void* data) noexcept {
  if (!data) return;
  const Header h = header(data);
  auto& c = cache();
  if (h.tag != (h.size ^ tag_key)) {
    c.previous->raw_deleter()(data);
    return;
  }
  if (h.size <= largest) {
    std::lock_guard<std::mutex> lock(c.mutex);
    if (c.bytes + h.size + alignment <= bound) {
      try {
        c.free[h.size].push_back(data);
        c.bytes += h.size + alignment;
        return;
      } catch (const std::bad_alloc&) {  // no room for the entry: the block goes back to malloc
      }
    }
  }
  std::free(static_cast<char*>(data) - alignment);
}

class BlockCache final : public c10::Allocator {
 public:
  c10::DataPtr allocate(std::size_t n) const override {
    if (n == 0) return {nullptr, nullptr, &release, c10::Device(c10::DeviceType::CPU)};
    if (n > static_cast<std::size_t>(PTRDIFF_MAX) - 2 * alignment) throw std::bad_alloc();  // as c10's: no wrap-around
    const std::size_t size = (n + alignment - 1) / alignment * alignment;
    void* data = take(size);
    if (!data) {
      void* base = nullptr;
      if (posix_memalign(&base, alignment, size + alignment) != 0) throw std::bad_alloc();
      data = static_cast<char*>(base) + alignment;
      header(data) = {size, size ^ tag_key};
    }
    return {data, data, &release, c10::Device(c10::DeviceType::CPU)};
  }
  c10::DeleterFnPtr raw_deleter() const override { return &release; }

 private:
  static void* take(std::size_t size) {
    auto& c = cache();
    std::lock_guard<std::mutex> lock(c.mutex);
    const auto it = c.free.find(size);
    if (it == c.free.end() || it->second.empty()) return nullptr;
    void* data = it->second.back();
    it->second.pop_back();
    c.bytes -= size + alignment;
    return data;
  }
};

}  // namespace

void install_block_cache() {
#if !defined(__SANITIZE_ADDRESS__)
  static std::once_flag once;
  std::call_once(once, [] {
    cache().previous = c10::GetAllocator(c10::DeviceType::CPU);
    c10::SetAllocator(c10::DeviceType::CPU, new BlockCache, 1);  // never destroyed, as the cache
  });
#endif
}

std::size_t block_cache_bytes() {
  auto& c = cache();
  std::lock_guard<std::mutex> lock(c.mutex);
  return c.bytes;
}

}  // namespace rle::engine
