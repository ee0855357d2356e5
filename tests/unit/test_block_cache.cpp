// The engine's CPU allocator: freed tensors' blocks are reused by size, aligned, intact.
#include "../support/torch_doctest.hpp"

#include <cstdint>
#include <thread>
#include <vector>

#include "runtime/block_cache.hpp"

using rle::engine::block_cache_bytes;

TEST_CASE("the block cache reuses a freed tensor's block for the same size, and only for it") {
  rle::engine::install_block_cache();
#if defined(__SANITIZE_ADDRESS__)
  MESSAGE("AddressSanitizer build: the cache is not installed");
#else
  auto a = torch::empty({1000});
  void* block = a.data_ptr();
  CHECK(reinterpret_cast<std::uintptr_t>(block) % 64 == 0);
  const auto before = block_cache_bytes();
  a = torch::Tensor();
  CHECK(block_cache_bytes() == before + 4096);  // 4,000 bytes rounded up to 64-byte units, and the header
  auto other = torch::empty({3000});            // another size: a new block
  CHECK(other.data_ptr() != block);
  auto b = torch::full({1000}, 2.5f);  // the same size: the freed block
  CHECK(b.data_ptr() == block);
  CHECK(block_cache_bytes() == before);
  CHECK(b.sum().item<float>() == 2500.0f);
  auto empty = torch::empty({0});
  CHECK(empty.numel() == 0);
  // LibTorch's raw interface, which some kernels use, goes through the same blocks.
  auto* allocator = c10::GetAllocator(c10::DeviceType::CPU);
  void* raw = allocator->raw_allocate(4000);
  CHECK(reinterpret_cast<std::uintptr_t>(raw) % 64 == 0);
  allocator->raw_deallocate(raw);
  b = torch::Tensor();
  auto c = torch::empty({1000});
  CHECK((c.data_ptr() == block || c.data_ptr() == raw));
#endif
}

TEST_CASE("the block cache passes blocks over 64 MiB back at once, and serves threads apart") {
  rle::engine::install_block_cache();
#if !defined(__SANITIZE_ADDRESS__)
  const auto before = block_cache_bytes();
  { auto big = torch::empty({(std::int64_t{64} << 20) / 4 + 1}); }  // 64 MiB and 4 bytes, freed
  CHECK(block_cache_bytes() == before);
#endif
  // Threads allocating and freeing the same sizes at once: no block is handed to two live tensors.
  std::vector<std::thread> threads;
  std::vector<int> failures(4);
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([t, &failures] {
      for (int i = 0; i < 2000; ++i) {
        auto x = torch::full({100 + 37 * (i % 5)}, static_cast<float>(t));
        std::this_thread::yield();
        failures[t] += (x != static_cast<float>(t)).any().item<bool>();
      }
    });
  for (auto& t : threads) t.join();
  CHECK(failures == std::vector<int>(4, 0));
}
