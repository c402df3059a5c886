"""cornerpipe on FPGA boards: the UART protocol (:mod:`.protocol`), the host program that
speaks it (:mod:`.host`), the board-independent design (:mod:`.core`: UART, protocol engine,
processor, keypoint FIFO), the board tops and their bitstream builds (:mod:`.tops`,
:mod:`.build`) and the whole design in Verilator behind a TCP socket (:mod:`.simulate`)."""
