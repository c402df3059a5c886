// Streams beats through the Verilated processor, one clock cycle per loop iteration.
//
// usage: harness IN SETTINGS OUT KEYPOINTS END_BIT STALLS SEED EXPECTED IDLE_LIMIT [VCD]
//   IN        raw little-endian uint32 words, IN_WORDS per input beat
//   SETTINGS  text lines "beat threshold width height edge": runtime inputs from that beat on
//             (edge only where the processor has ORB features),
//             driven a cycle before the beat is offered (a frame takes the size of the cycle
//             before its SOF is taken)
//   OUT       written: OUT_WORDS uint32 words per output beat
//   KEYPOINTS written: KEYPOINT_WORDS uint32 words per keypoint-list beat
//   END_BIT   the bit of a keypoint-list beat that marks a frame's end beat
//   STALLS    chance per cycle of an input gap, and independently of a stall on each output
//   EXPECTED  stop after this many output beats and an end beat on the keypoint list (0: when
//             the input is exhausted and both outputs have been idle for IDLE_LIMIT cycles)
// On success one JSON line goes to stdout: "cycles" from the first beat in to the last beat
// out, "errors" (the processor's count at the end), "clocked" (every clock cycle simulated),
// and "loop_seconds" and "loop_cpu_seconds", the wall and processor time of the clocking loop
// alone (no process start, no file I/O).
#include <chrono>
#include <cmath>
#include <ctime>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <type_traits>
#include <vector>

// Verilator escapes the "__" of Amaranth's port names (i__valid) as "___05F".
#include "Vtop.h"
#include "Vtop___024root.h"
#include "ports.h"
#include "verilated.h"
#ifdef CORNERPIPE_TRACE
#include "verilated_vcd_c.h"
#endif

struct Setting { uint64_t beat; uint32_t threshold, width, height, edge; };

// The falling edge of the clock, at which nothing in the model changes: no logic is sensitive
// to it, and the inputs are registers. Its eval() would only note the clock's new value for
// the next rising edge's trigger, at the cost of a whole eval() (the runtime's locks among
// it); where the model keeps that value under the name Verilator 5 gives it, it is set here
// instead. A model without that member is evaluated as before. A traced build evaluates the
// edge, for its waveform.
template <typename Root, typename = void> struct FallingEdge {
    static void apply(Vtop& top) { top.clk = 0; top.eval(); }
};
template <typename Root>
struct FallingEdge<Root, std::void_t<decltype(Root::__Vtrigprevexpr___TOP__clk__0)>> {
    static void apply(Vtop& top) { top.clk = 0; top.rootp->__Vtrigprevexpr___TOP__clk__0 = 0; }
};
static void falling_edge(Vtop& top) { FallingEdge<Vtop___024root>::apply(top); }

int main(int argc, char** argv) {
    if (argc < 10) {
        std::fprintf(stderr, "usage: %s IN SETTINGS OUT KEYPOINTS END_BIT STALLS SEED EXPECTED "
                     "IDLE_LIMIT [VCD]\n", argv[0]);
        return 2;
    }
    Verilated::commandArgs(1, argv);
    auto top = std::make_unique<Vtop>();
    constexpr int in_words = words_of<std::remove_reference_t<decltype(top->i___05Fpayload)>>();
    constexpr int out_words = words_of<std::remove_reference_t<decltype(top->o___05Fpayload)>>();
#ifdef CORNERPIPE_KEYPOINTS
    constexpr int keypoint_words =
        words_of<std::remove_reference_t<decltype(top->keypoints___05Fpayload)>>();
#else  // a processor generated without the keypoint list: an empty one is written
    constexpr int keypoint_words = 1;
#endif

    const std::vector<uint32_t> beats = read_words(argv[1]);
    const uint64_t beat_count = beats.size() / in_words;

    std::vector<Setting> settings;
    std::FILE* settings_file = std::fopen(argv[2], "r");
    Setting s;
    while (settings_file && std::fscanf(settings_file, "%lu %u %u %u %u", &s.beat, &s.threshold,
                                        &s.width, &s.height, &s.edge) == 5)
        settings.push_back(s);
    if (settings_file) std::fclose(settings_file);

    // A gap (or a stall) whenever a raw 64-bit draw falls below this bound: one integer
    // comparison per cycle, and none at all without stalls.
    const int end_bit = std::atoi(argv[5]);
    const double stalls = std::atof(argv[6]);
    const uint64_t stall_bound = uint64_t(std::ldexp(stalls, 64));
    std::mt19937_64 rng(std::strtoull(argv[7], nullptr, 10));
    auto pass = [&]() { return stall_bound == 0 || rng() >= stall_bound; };
    const uint64_t expected = std::strtoull(argv[8], nullptr, 10);
    const uint64_t idle_limit = std::strtoull(argv[9], nullptr, 10);

#ifdef CORNERPIPE_TRACE
    std::unique_ptr<VerilatedVcdC> trace;
    if (argc > 10) {
        Verilated::traceEverOn(true);
        trace = std::make_unique<VerilatedVcdC>();
        top->trace(trace.get(), 99);
        trace->open(argv[10]);
    }
    uint64_t time = 0;
#endif
    auto half_cycle = [&](int clk) {
        top->clk = clk;
        top->eval();
#ifdef CORNERPIPE_TRACE
        if (trace) trace->dump(time);
        time += 5;
#endif
    };

    // The model's inputs are registers (verilator.py's _harness_top): whatever is set before
    // a rising edge is what the processor sees in the cycle that edge starts, and the
    // processor's outputs read after it belong to that same cycle.
    uint64_t edges = 0;
    auto clock = [&]() {
        half_cycle(1);
#ifdef CORNERPIPE_TRACE
        half_cycle(0);
#else
        falling_edge(*top);
#endif
        ++edges;
    };
    std::vector<uint32_t> output((expected ? expected : beat_count) * out_words);
    std::vector<uint32_t> keypoints(1024 * keypoint_words);
    uint64_t listed = 0, ends = 0;
    const auto start = std::chrono::steady_clock::now();
    const std::clock_t start_cpu = std::clock();
    half_cycle(0);  // the initial state, with the clock low

    uint64_t index = 0, cycle = 0, idle = 0, produced = 0, next_setting = 0;
    int64_t first = -1, last = -1;
    while (true) {
        bool settling = false;
        while (next_setting < settings.size() && settings[next_setting].beat <= index) {
            top->threshold = settings[next_setting].threshold;
            top->width = settings[next_setting].width;
            top->height = settings[next_setting].height;
#ifdef CORNERPIPE_EDGE
            top->edge = settings[next_setting].edge;
#endif
            ++next_setting;
            settling = true;
        }
        const bool offered = !settling && index < beat_count && pass();
        if (offered) store(top->i___05Fpayload, &beats[index * in_words]);
        top->i___05Fvalid = offered;
        const bool ready = pass();
        top->o___05Fready = ready;
#ifdef CORNERPIPE_KEYPOINTS
        const bool listening = pass();
        top->keypoints___05Fready = listening;
#endif
        clock();
        if (offered && top->i___05Fready) {
            if (first < 0) first = int64_t(cycle);
            ++index;
        }
        if (ready && top->o___05Fvalid) {
            if ((produced + 1) * out_words > output.size()) output.resize(2 * output.size() + 64);
            load(top->o___05Fpayload, &output[produced * out_words]);
            ++produced;
            last = int64_t(cycle);
            idle = 0;
        } else {
            ++idle;
        }
#ifdef CORNERPIPE_KEYPOINTS
        if (listening && top->keypoints___05Fvalid) {
            if ((listed + 1) * keypoint_words > keypoints.size())
                keypoints.resize(2 * keypoints.size());
            uint32_t* keypoint = &keypoints[listed * keypoint_words];
            load(top->keypoints___05Fpayload, keypoint);
            ++listed;
            ends += (keypoint[end_bit / 32] >> (end_bit % 32)) & 1;
            idle = 0;
        }
#else
        ends = 1;
#endif
        ++cycle;
        if (expected && produced >= expected && ends > 0) break;
        if (index >= beat_count && idle > idle_limit) break;
    }
    clock();  // the last cycle's edge, which the error count may still depend on
    const std::chrono::duration<double> loop = std::chrono::steady_clock::now() - start;
    const double loop_cpu = double(std::clock() - start_cpu) / CLOCKS_PER_SEC;
#ifdef CORNERPIPE_TRACE
    if (trace) trace->close();
#endif

    std::FILE* out = std::fopen(argv[3], "wb");
    if (!out || std::fwrite(output.data(), 4, produced * out_words, out) != produced * out_words
        || std::fclose(out) != 0) {
        std::fprintf(stderr, "cannot write %s\n", argv[3]);
        return 3;
    }
    std::FILE* listing = std::fopen(argv[4], "wb");
    if (!listing || std::fwrite(keypoints.data(), 4, listed * keypoint_words, listing)
                        != listed * keypoint_words
        || std::fclose(listing) != 0) {
        std::fprintf(stderr, "cannot write %s\n", argv[4]);
        return 3;
    }
    std::printf("{\"cycles\": %lld, \"errors\": %u, \"clocked\": %llu, \"loop_seconds\": %.9g, "
                "\"loop_cpu_seconds\": %.9g}\n",
                first < 0 ? 0LL : (long long)(last - first + 1), unsigned(top->errors),
                (unsigned long long)edges, loop.count(), loop_cpu);
    top->final();
    return 0;
}
