// What both Verilator harnesses (harness.cpp, ip_harness.cpp) do with a Verilated port and
// with their input files: a port of any width set from, or read into, little-endian uint32
// words (Verilator holds up to 64 bits in an integer, wider ports as VlWide words), and a
// file of such words read whole.
#pragma once

#include <cstdint>
#include <cstdio>
#include <type_traits>
#include <vector>

template <typename T> constexpr int words_of() {
    if constexpr (std::is_integral_v<T>) return sizeof(T) > 4 ? 2 : 1;
    else return T::Words;
}

template <typename T> void store(T& port, const uint32_t* words) {
    if constexpr (std::is_integral_v<T>) {
        uint64_t value = words[0];
        if constexpr (sizeof(T) > 4) value |= uint64_t(words[1]) << 32;
        port = T(value);
    } else {
        for (int k = 0; k < T::Words; ++k) port[k] = words[k];
    }
}

template <typename T> void load(const T& port, uint32_t* words) {
    if constexpr (std::is_integral_v<T>) {
        uint64_t value = port;
        words[0] = uint32_t(value);
        if constexpr (sizeof(T) > 4) words[1] = uint32_t(value >> 32);
    } else {
        for (int k = 0; k < T::Words; ++k) words[k] = port[k];
    }
}

static std::vector<uint32_t> read_words(const char* path) {
    std::vector<uint32_t> words;
    std::FILE* file = std::fopen(path, "rb");
    if (!file) return words;
    std::fseek(file, 0, SEEK_END);
    words.resize(std::size_t(std::ftell(file)) / 4);
    std::fseek(file, 0, SEEK_SET);
    if (std::fread(words.data(), 4, words.size(), file) != words.size()) words.clear();
    std::fclose(file);
    return words;
}
