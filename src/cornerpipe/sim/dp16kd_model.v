// A behavioural model of the Lattice ECP5 DP16KD block RAM, for simulating the processor
// with ecp5_block_rams (cornerpipe/gateware/line_memory.py). It models only the use made of the
// block there, from Lattice TN1264 (ECP5 memory usage guide): port A writes (CEA, WEA), port B
// reads (CEB), both ports DATA_WIDTH_x bits wide (18, 9, 4, 2 or 1) with the word address in
// ADx13 down to the bits that select within a word; REGMODE_B = "OUTREG" adds port B's output
// register, enabled by OCEB. Reads of port A, writes of port B, the chip selects, the resets
// and the byte enables are not modelled.
module DP16KD #(
    parameter DATA_WIDTH_A = 18,
    parameter DATA_WIDTH_B = 18,
    parameter REGMODE_A = "NOREG",
    parameter REGMODE_B = "NOREG",
    parameter RESETMODE = "SYNC",
    parameter ASYNC_RESET_RELEASE = "SYNC",
    parameter CSDECODE_A = "0b000",
    parameter CSDECODE_B = "0b000",
    parameter WRITEMODE_A = "NORMAL",
    parameter WRITEMODE_B = "NORMAL",
    parameter GSR = "AUTO"
) (
    input CLKA, CEA, OCEA, WEA, RSTA, CSA0, CSA1, CSA2,
    input ADA0, ADA1, ADA2, ADA3, ADA4, ADA5, ADA6, ADA7, ADA8, ADA9, ADA10, ADA11, ADA12, ADA13,
    input DIA0, DIA1, DIA2, DIA3, DIA4, DIA5, DIA6, DIA7, DIA8, DIA9, DIA10, DIA11, DIA12, DIA13, DIA14, DIA15, DIA16, DIA17,
    input CLKB, CEB, OCEB, WEB, RSTB, CSB0, CSB1, CSB2,
    input ADB0, ADB1, ADB2, ADB3, ADB4, ADB5, ADB6, ADB7, ADB8, ADB9, ADB10, ADB11, ADB12, ADB13,
    output DOB0, DOB1, DOB2, DOB3, DOB4, DOB5, DOB6, DOB7, DOB8, DOB9, DOB10, DOB11, DOB12, DOB13, DOB14, DOB15, DOB16, DOB17
);
    localparam WIDTH = DATA_WIDTH_B;
    localparam LOW_BITS = WIDTH == 18 ? 4 : WIDTH == 9 ? 3 : WIDTH == 4 ? 2 : WIDTH == 2 ? 1 : 0;
    localparam WORDS = 16384 >> LOW_BITS;

    wire [13:0] address_a = {ADA13, ADA12, ADA11, ADA10, ADA9, ADA8, ADA7, ADA6, ADA5, ADA4, ADA3, ADA2, ADA1, ADA0};
    wire [13:0] address_b = {ADB13, ADB12, ADB11, ADB10, ADB9, ADB8, ADB7, ADB6, ADB5, ADB4, ADB3, ADB2, ADB1, ADB0};
    wire [17:0] data_in = {DIA17, DIA16, DIA15, DIA14, DIA13, DIA12, DIA11, DIA10, DIA9, DIA8, DIA7, DIA6, DIA5, DIA4, DIA3, DIA2, DIA1, DIA0};

    reg [WIDTH-1:0] words [0:WORDS-1];
    reg [WIDTH-1:0] read_latch = 0;    // the word read by port B
    reg [WIDTH-1:0] read_output = 0;   // port B's output register

    always @(posedge CLKA)
        if (CEA && WEA)
            words[address_a[13:LOW_BITS]] <= data_in[WIDTH-1:0];

    always @(posedge CLKB) begin
        if (CEB)
            read_latch <= words[address_b[13:LOW_BITS]];
        if (OCEB)
            read_output <= read_latch;
    end

    wire [17:0] data_out = REGMODE_B == "OUTREG" ? read_output : read_latch;
    assign {DOB17, DOB16, DOB15, DOB14, DOB13, DOB12, DOB11, DOB10, DOB9, DOB8, DOB7, DOB6, DOB5, DOB4, DOB3, DOB2, DOB1, DOB0} = data_out;
endmodule
