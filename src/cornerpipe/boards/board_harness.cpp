// The Verilated board design (BoardCore: UART, protocol engine, processor, keypoint FIFO)
// with its UART lines bridged to a TCP socket: bytes from the client go onto rx as UART
// frames (8N1, DIVISOR clock cycles per bit), frames the design sends on tx come back as
// bytes. One client at a time; the design keeps its state from one client to the next, like
// a board on its USB cable.
//
// usage: board_harness HOST PORT DIVISOR
//   PORT 0 picks a free port. Once listening, one JSON line goes to stdout:
//   {"listening": "HOST:PORT"}. The harness runs until it is killed.
#include <arpa/inet.h>
#include <cerrno>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <memory>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>
#include <vector>

#include "Vtop.h"
#include "verilated.h"

// Cycles between looks at the socket while bytes move, and the wait when nothing does.
static const uint64_t POLL_EVERY = 256;
static const int IDLE_WAIT_MS = 2;

int main(int argc, char** argv) {
    if (argc < 4) {
        std::fprintf(stderr, "usage: %s HOST PORT DIVISOR\n", argv[0]);
        return 2;
    }
    std::signal(SIGPIPE, SIG_IGN);
    const int divisor = std::atoi(argv[3]);
    int server = socket(AF_INET, SOCK_STREAM, 0);
    int yes = 1;
    setsockopt(server, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(uint16_t(std::atoi(argv[2])));
    if (inet_pton(AF_INET, argv[1], &address.sin_addr) != 1) {
        std::fprintf(stderr, "not an IPv4 address: %s\n", argv[1]);
        return 2;
    }
    if (bind(server, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
        listen(server, 1) != 0) {
        std::fprintf(stderr, "cannot listen on %s:%s: %s\n", argv[1], argv[2],
                     std::strerror(errno));
        return 2;
    }
    socklen_t length = sizeof address;
    getsockname(server, reinterpret_cast<sockaddr*>(&address), &length);
    std::printf("{\"listening\": \"%s:%d\"}\n", argv[1], ntohs(address.sin_port));
    std::fflush(stdout);

    auto context = std::make_unique<VerilatedContext>();
    auto top = std::make_unique<Vtop>(context.get());
    top->clk = 0;
    top->rx = 1;
    top->eval();

    std::deque<uint8_t> to_board, to_host;
    // The host-to-board UART: the frame being sent, bit by bit.
    int rx_bit = -1, rx_timer = 0;
    uint16_t rx_frame = 0;
    // The board-to-host UART: the frame being sampled.
    int tx_bit = -1, tx_timer = 0;
    uint16_t tx_frame = 0;
    uint64_t cycle = 0, quiet = 0;
    char buffer[65536];

    for (;;) {
        int client = accept(server, nullptr, nullptr);
        if (client < 0) continue;
        setsockopt(client, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
        bool open = true;
        while (open) {
            // Host to board.
            if (rx_bit < 0 && !to_board.empty()) {
                rx_frame = uint16_t((to_board.front() << 1) | 0x200);   // start, data, stop
                to_board.pop_front();
                rx_bit = 0;
                rx_timer = divisor;
            }
            if (rx_bit >= 0) {
                top->rx = (rx_frame >> rx_bit) & 1;
                if (--rx_timer == 0) {
                    rx_timer = divisor;
                    if (++rx_bit == 10) rx_bit = -1;
                }
            } else {
                top->rx = 1;
            }
            top->clk = 1;
            top->eval();
            top->clk = 0;
            top->eval();
            ++cycle;
            // Board to host: the middle of each bit, from the start bit's first cycle.
            if (tx_bit < 0) {
                if (!top->tx) {
                    tx_bit = 0;
                    tx_timer = divisor / 2;
                    tx_frame = 0;
                }
            } else if (--tx_timer == 0) {
                tx_frame |= uint16_t(top->tx & 1) << tx_bit;
                tx_timer = divisor;
                if (++tx_bit == 10) {
                    if ((tx_frame & 1) == 0 && (tx_frame >> 9) == 1)
                        to_host.push_back(uint8_t(tx_frame >> 1));
                    tx_bit = -1;
                    tx_timer = 0;
                }
            }
            bool busy = rx_bit >= 0 || tx_bit >= 0 || !to_board.empty();
            quiet = busy ? 0 : quiet + 1;
            if (cycle % POLL_EVERY) continue;
            // The socket: send what the board said, take what the host says. When nothing
            // has moved for a while, wait a little for the host instead of spinning (the
            // design's clock keeps running, so its timeouts still expire).
            while (!to_host.empty()) {
                std::size_t count = 0;
                for (; count < to_host.size() && count < sizeof buffer; ++count)
                    buffer[count] = char(to_host[count]);
                ssize_t sent = send(client, buffer, count, MSG_DONTWAIT);
                if (sent <= 0) {
                    if (sent < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
                    open = false;
                    break;
                }
                to_host.erase(to_host.begin(), to_host.begin() + sent);
            }
            pollfd watch{client, POLLIN, 0};
            int wait = (quiet > 16 * 10 * uint64_t(divisor) && to_host.empty()) ? IDLE_WAIT_MS : 0;
            if (poll(&watch, 1, wait) > 0) {
                ssize_t got = recv(client, buffer, sizeof buffer, MSG_DONTWAIT);
                if (got > 0) {
                    to_board.insert(to_board.end(), buffer, buffer + got);
                } else if (got == 0 || (errno != EAGAIN && errno != EWOULDBLOCK)) {
                    open = false;
                }
            }
        }
        close(client);
        to_board.clear();
        to_host.clear();
    }
}
