#include "block_cache.hpp"

#include <c10/core/Allocator.h>

#include <cstdlib>
#include <mutex>
#include <new>
#include <unordered_map>
#include <vector>

namespace rle::engine {
namespace {

// Each block starts with a header of one alignment unit holding its size, so that the deleter,
// given the data pointer alone (LibTorch's raw interface), knows where to file it.
constexpr std::size_t alignment = 64;           // as c10's CPU allocator
constexpr std::size_t largest = 64 << 20;       // larger blocks go back to malloc at once
constexpr std::size_t bound = std::size_t{1} << 30;  // what the cache may hold

struct Cache {
  std::mutex mutex;
  std::unordered_map<std::size_t, std::vector<void*>> free;  // data pointers by block size
  std::size_t bytes = 0;
};

// Never destroyed: tensors outlive static destructors.
Cache& cache() {
  static auto* c = new Cache;
  return *c;
}

std::size_t& header(void* data) { return *reinterpret_cast<std::size_t*>(static_cast<char*>(data) - alignment); }

void release(void* data) {
  if (!data) return;
  const std::size_t size = header(data);
  if (size <= largest) {
    auto& c = cache();
    std::lock_guard<std::mutex> lock(c.mutex);
    if (c.bytes + size <= bound) {
      c.free[size].push_back(data);
      c.bytes += size;
      return;
    }
  }
  std::free(static_cast<char*>(data) - alignment);
}

class BlockCache final : public c10::Allocator {
 public:
  c10::DataPtr allocate(std::size_t n) const override {
    if (n == 0) return {nullptr, nullptr, &release, c10::Device(c10::DeviceType::CPU)};
    const std::size_t size = (n + alignment - 1) / alignment * alignment;
    void* data = take(size);
    if (!data) {
      void* base = nullptr;
      if (posix_memalign(&base, alignment, size + alignment) != 0) throw std::bad_alloc();
      data = static_cast<char*>(base) + alignment;
      header(data) = size;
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
    c.bytes -= size;
    return data;
  }
};

}  // namespace

void install_block_cache() {
#if !defined(__SANITIZE_ADDRESS__)
  static BlockCache allocator;
  static std::once_flag once;
  std::call_once(once, [] { c10::SetAllocator(c10::DeviceType::CPU, &allocator, 1); });
#endif
}

std::size_t block_cache_bytes() {
  auto& c = cache();
  std::lock_guard<std::mutex> lock(c.mutex);
  return c.bytes;
}

}  // namespace rle::engine
