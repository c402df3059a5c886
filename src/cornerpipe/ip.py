"""``cornerpipe ip``: the IP core's file set, all generated from the processor's configuration
and the register map (:mod:`cornerpipe.gateware.axi.registers`): the Verilog, a FuseSoC
CAPI=2 core with a Verilator lint target and its waivers, the register map as a C header, a
Python module and a Markdown table, and an instantiation template."""

import re
from importlib import metadata
from pathlib import Path

from .files import write_text
from .gateware.axi.core import IP_NAME, AxiTop
from .gateware.axi.registers import c_header, markdown_table, python_module
from .spec import ParameterError

__all__ = ["IP_NAME", "LINT_WAIVERS", "RESERVED_WORDS", "check_module_name", "ip_files",
           "write_ip"]

#: A Verilog (and SystemVerilog) simple identifier.
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_$]*")

def _words(text):
    return frozenset(text.split())


#: The reserved words of Verilog-2005 (IEEE 1364-2005, Annex B) and those SystemVerilog adds
#: (IEEE 1800-2017, Annex B, which holds both). Amaranth writes a module so named as an
#: escaped identifier (``module \begin``), but an instantiation written as the template
#: writes it, or by anyone who reads the name off the command line, does not compile.
RESERVED_WORDS = {
    "Verilog-2005": _words("""
        always and assign automatic begin buf bufif0 bufif1 case casex casez cell cmos config
        deassign default defparam design disable edge else end endcase endconfig endfunction
        endgenerate endmodule endprimitive endspecify endtable endtask event for force forever
        fork function generate genvar highz0 highz1 if ifnone incdir include initial inout
        input instance integer join large liblist library localparam macromodule medium module
        nand negedge nmos nor noshowcancelled not notif0 notif1 or output parameter pmos
        posedge primitive pull0 pull1 pulldown pullup pulsestyle_ondetect pulsestyle_onevent
        rcmos real realtime reg release repeat rnmos rpmos rtran rtranif0 rtranif1 scalared
        showcancelled signed small specify specparam strong0 strong1 supply0 supply1 table task
        time tran tranif0 tranif1 tri tri0 tri1 triand trior trireg unsigned use uwire vectored
        wait wand weak0 weak1 while wire wor xnor xor"""),
    "SystemVerilog": _words("""
        accept_on alias always_comb always_ff always_latch assert assume before bind bins
        binsof bit break byte chandle checker class clocking const constraint context continue
        cover covergroup coverpoint cross dist do endchecker endclass endclocking endgroup
        endinterface endpackage endprogram endproperty endsequence enum eventually expect
        export extends extern final first_match foreach forkjoin global iff ignore_bins
        illegal_bins implements implies import inside int interconnect interface intersect
        join_any join_none let local logic longint matches modport nettype new nexttime null
        package packed priority program property protected pure rand randc randcase
        randsequence ref reject_on restrict return s_always s_eventually s_nexttime s_until
        s_until_with sequence shortint shortreal soft solve static string strong struct super
        sync_accept_on sync_reject_on tagged this throughout timeprecision timeunit type typedef
        union unique unique0 until until_with untyped var virtual void wait_order weak wildcard
        with within"""),
}


def check_module_name(name):
    """``name`` if it can name the generated module (a Verilog identifier that neither
    Verilog-2005 nor SystemVerilog reserves), else :class:`~cornerpipe.spec.ParameterError`
    for the parameter ``name``."""
    if not isinstance(name, str) or not _IDENTIFIER.fullmatch(name):
        raise ParameterError("name", "must be a Verilog identifier (a letter or _, then "
                                     f"letters, digits, _ or $), not {name!r}")
    for language, words in RESERVED_WORDS.items():
        if name in words:
            raise ParameterError("name", "must be an identifier that Verilog-2005 and "
                                         f"SystemVerilog do not reserve, not {name!r} (a "
                                         f"{language} keyword)")
    return name

#: The Verilator warnings (``-Wall``) that Amaranth's generated netlist code gives, measured
#: on 64-wide cores at 1 and 4 lanes: zero-extensions and truncations it leaves implicit,
#: descending bit ranges of memories, unused bits of wide intermediate values (and of the
#: ignored AXI ``prot`` inputs), initial values of procedural variables, case statements with
#: a default elsewhere, names reused in nested scopes, and the submodules' names (one file
#: holds them all, so they cannot match the file's name).
LINT_WAIVERS = ("WIDTHEXPAND", "WIDTHTRUNC", "ASCRANGE", "UNUSEDSIGNAL", "PROCASSINIT",
                "CASEINCOMPLETE", "VARHIDDEN", "DECLFILENAME")


def _verilog(config, name):
    from amaranth.back import verilog
    top = AxiTop(config)
    return verilog.convert(top, name=name, ports=top.ports, emit_src=False), top


def _waivers(name):
    lines = ["`verilator_config",
             f"// Warnings from the netlist Amaranth generates for {name}, not from its design."]
    lines += [f'lint_off -rule {rule} -file "*{name}.v"' for rule in LINT_WAIVERS]
    return "\n".join(lines) + "\n"


def _core(config, name):
    version = metadata.version("cornerpipe")
    return f"""CAPI=2:
name: cornerpipe:ip:{name}:{version}
description: >-
  FAST corner detector (cornerpipe {version}): AXI4-Stream video in, dense and keypoint
  AXI4-Streams out, AXI4-Lite registers, irq. max_width {config.max_width}, max_height
  {config.max_height}, {config.lanes} pixel(s) per clock, {config.options.describe()}.

filesets:
  rtl:
    files:
      - {name}.v: {{file_type: verilogSource}}
      - {name}.vlt: {{file_type: vlt}}

targets:
  default: &default
    filesets: [rtl]
    toplevel: {name}
  lint:
    <<: *default
    default_tool: verilator
    tools:
      verilator:
        mode: lint-only
        verilator_options: [-Wall]
"""


def _instance(top, name):
    """A Verilog instantiation template: a wire per port, the instance connecting them."""
    lines = [f"// {name}: an instantiation template, generated by cornerpipe ip.", ""]
    ports = [(str(port.name), len(port)) for port in top.ports]
    lines += [f"wire {f'[{width - 1}:0] ' if width > 1 else ''}{port};" for port, width in ports]
    lines += ["", f"{name} {name}_0 ("]
    lines += [f"    .{port}({port}){',' if index < len(ports) - 1 else ''}"
              for index, (port, _) in enumerate(ports)]
    lines.append(");")
    return "\n".join(lines) + "\n"


def ip_files(config, name=IP_NAME):
    """{file name: text} of the IP core for ``config`` (a ProcessorConfig with keypoints),
    its module called ``name`` (see :func:`check_module_name`)."""
    check_module_name(name)
    verilog_text, top = _verilog(config, name)
    registers = top.ip.registers
    prefix = name.upper()
    return {
        f"{name}.v": verilog_text,
        f"{name}.vlt": _waivers(name),
        f"{name}.core": _core(config, name),
        f"{name}_regs.h": c_header(registers, prefix=prefix),
        f"{name}_regs.py": python_module(registers),
        f"{name}_regs.md": markdown_table(registers),
        f"{name}_instance.v": _instance(top, name),
    }


def write_ip(config, directory, name=IP_NAME):
    """Write :func:`ip_files` into ``directory``; returns the paths written."""
    return [write_text(Path(directory) / file, text)
            for file, text in ip_files(config, name).items()]
