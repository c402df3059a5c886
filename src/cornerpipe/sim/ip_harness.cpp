// Drives the Verilated IP core (cornerpipe_fast_ip's top, AxiTop) as a driver and a camera
// drive it: register accesses on AXI4-Lite and frames on the video stream, from a script,
// with both output streams taken. One clock cycle per loop iteration: the inputs are set,
// the design is evaluated with the clock low so that every handshake reads its ready and
// valid, and the rising edge then makes the transfers that were seen.
//
// usage: ip_harness IN SCRIPT KEYPOINTS STALLS SEED CYCLE_LIMIT
//   IN           raw little-endian uint32 words per video beat: tdata's words, then a word
//                whose bit 0 is tuser (start of frame) and bit 1 tlast (end of line)
//   SCRIPT       text lines, run in order:
//                  reset N     aresetn low for N cycles
//                  write A V   AXI4-Lite: V written to byte address A
//                  read A      AXI4-Lite: address A read
//                  frame S C   video beats S .. S + C - 1 offered, then clocked until the
//                              keypoint stream's end beat of that frame is taken
//                  irq         clocked until irq is high
//   KEYPOINTS    written: per keypoint beat taken, tdata's words and then a word holding
//                tlast (1 on a frame's end beat)
//   STALLS       the chance per cycle of a gap on the video stream and, each on its own, of a
//                stall on each output stream
//   SEED         the gaps' and stalls' random seed
//   CYCLE_LIMIT  the most cycles one line of the script may take; past it the harness stops
//                with exit status 4
// One JSON line per access to stdout, {"write": A, "resp": R} or {"read": A, "data": D,
// "resp": R}, and at the end {"cycles": N, "dense": beats taken from the dense stream}.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "Vtop.h"
#include "ports.h"
#include "verilated.h"

int main(int argc, char** argv) {
    if (argc < 7) {
        std::fprintf(stderr, "usage: %s IN SCRIPT KEYPOINTS STALLS SEED CYCLE_LIMIT\n", argv[0]);
        return 2;
    }
    Verilated::commandArgs(1, argv);
    auto top = std::make_unique<Vtop>();
    constexpr int data_words =
        words_of<std::remove_reference_t<decltype(top->s_axis_video_tdata)>>();
    constexpr int keypoint_words =
        words_of<std::remove_reference_t<decltype(top->m_axis_keypoints_tdata)>>();
    const std::vector<uint32_t> video = read_words(argv[1]);
    const uint64_t beat_count = video.size() / (data_words + 1);
    std::FILE* script = std::fopen(argv[2], "r");
    if (!script) {
        std::fprintf(stderr, "cannot read %s\n", argv[2]);
        return 3;
    }
    const double stalls = std::atof(argv[4]);
    const uint64_t stall_bound = uint64_t(std::ldexp(stalls, 64));
    std::mt19937_64 rng(std::strtoull(argv[5], nullptr, 10));
    auto pass = [&]() { return stall_bound == 0 || rng() >= stall_bound; };
    const uint64_t cycle_limit = std::strtoull(argv[6], nullptr, 10);

    std::vector<uint32_t> keypoints;
    uint64_t cycles = 0, dense = 0, ends = 0;
    // One clock cycle with the inputs as set: `before` runs with the clock low, where it sees
    // the handshakes of this cycle, which the rising edge after it carries out.
    auto cycle = [&](auto before) {
        top->m_axis_dense_tready = pass();
        top->m_axis_keypoints_tready = pass();
        top->aclk = 0;
        top->eval();
        before();
        if (top->m_axis_dense_tvalid && top->m_axis_dense_tready) ++dense;
        if (top->m_axis_keypoints_tvalid && top->m_axis_keypoints_tready) {
            const std::size_t at = keypoints.size();
            keypoints.resize(at + keypoint_words + 1);
            load(top->m_axis_keypoints_tdata, &keypoints[at]);
            keypoints[at + keypoint_words] = top->m_axis_keypoints_tlast;
            ends += top->m_axis_keypoints_tlast;
        }
        top->aclk = 1;
        top->eval();
        ++cycles;
    };
    auto nothing = []() {};
    auto stuck = [&](const char* line) {
        std::fprintf(stderr, "'%s' did not finish within %llu cycles\n", line,
                     (unsigned long long)cycle_limit);
        return 4;
    };

    top->aresetn = 0;
    top->s_axis_video_tvalid = 0;
    top->s_axi_ctrl_awvalid = top->s_axi_ctrl_wvalid = top->s_axi_ctrl_arvalid = 0;
    top->s_axi_ctrl_bready = top->s_axi_ctrl_rready = 1;
    top->s_axi_ctrl_awprot = top->s_axi_ctrl_arprot = 0;
    char text[256];
    while (std::fgets(text, sizeof text, script)) {
        text[std::strcspn(text, "\n")] = 0;
        char command[16] = "";
        unsigned long long a = 0, b = 0;
        if (std::sscanf(text, "%15s %llu %llu", command, &a, &b) < 1) continue;
        const std::string name = command;
        uint64_t spent = 0;
        if (name == "reset") {
            top->aresetn = 0;
            for (unsigned long long k = 0; k < a; ++k) cycle(nothing);
            top->aresetn = 1;
        } else if (name == "write") {
            top->s_axi_ctrl_awaddr = a;
            top->s_axi_ctrl_wdata = uint32_t(b);
            top->s_axi_ctrl_wstrb = 0xF;
            top->s_axi_ctrl_awvalid = top->s_axi_ctrl_wvalid = 1;
            int resp = -1;
            while (resp < 0) {
                if (spent++ == cycle_limit) return stuck(text);
                bool address_taken = false, data_taken = false;
                cycle([&]() {
                    address_taken = top->s_axi_ctrl_awvalid && top->s_axi_ctrl_awready;
                    data_taken = top->s_axi_ctrl_wvalid && top->s_axi_ctrl_wready;
                    if (top->s_axi_ctrl_bvalid) resp = top->s_axi_ctrl_bresp;
                });
                if (address_taken) top->s_axi_ctrl_awvalid = 0;
                if (data_taken) top->s_axi_ctrl_wvalid = 0;
            }
            std::printf("{\"write\": %llu, \"resp\": %d}\n", a, resp);
        } else if (name == "read") {
            top->s_axi_ctrl_araddr = a;
            top->s_axi_ctrl_arvalid = 1;
            int resp = -1;
            uint32_t data = 0;
            while (resp < 0) {
                if (spent++ == cycle_limit) return stuck(text);
                bool address_taken = false;
                cycle([&]() {
                    address_taken = top->s_axi_ctrl_arvalid && top->s_axi_ctrl_arready;
                    if (top->s_axi_ctrl_rvalid) {
                        resp = top->s_axi_ctrl_rresp;
                        data = top->s_axi_ctrl_rdata;
                    }
                });
                if (address_taken) top->s_axi_ctrl_arvalid = 0;
            }
            std::printf("{\"read\": %llu, \"data\": %u, \"resp\": %d}\n", a, data, resp);
        } else if (name == "frame") {
            if (a + b > beat_count) {
                std::fprintf(stderr, "'%s': the input holds %llu beats\n", text,
                             (unsigned long long)beat_count);
                return 3;
            }
            uint64_t next = a;
            const uint64_t end = a + b, ends_before = ends;
            while (next < end || ends == ends_before) {
                if (spent++ == cycle_limit) return stuck(text);
                const bool offered = next < end && pass();
                top->s_axis_video_tvalid = offered;
                if (offered) {
                    const uint32_t* beat = &video[next * (data_words + 1)];
                    store(top->s_axis_video_tdata, beat);
                    top->s_axis_video_tuser = beat[data_words] & 1;
                    top->s_axis_video_tlast = (beat[data_words] >> 1) & 1;
                }
                cycle([&]() { next += offered && top->s_axis_video_tready; });
            }
            top->s_axis_video_tvalid = 0;
        } else if (name == "irq") {
            while (!top->irq) {
                if (spent++ == cycle_limit) return stuck(text);
                cycle(nothing);
            }
        } else {
            std::fprintf(stderr, "unknown script line '%s'\n", text);
            return 2;
        }
    }
    std::fclose(script);

    std::FILE* listing = std::fopen(argv[3], "wb");
    if (!listing || std::fwrite(keypoints.data(), 4, keypoints.size(), listing)
                        != keypoints.size()
        || std::fclose(listing) != 0) {
        std::fprintf(stderr, "cannot write %s\n", argv[3]);
        return 3;
    }
    std::printf("{\"cycles\": %llu, \"dense\": %llu}\n", (unsigned long long)cycles,
                (unsigned long long)dense);
    top->final();
    return 0;
}
