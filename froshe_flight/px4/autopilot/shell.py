"""The MAVLink shell (SERIAL_CONTROL on the shell device) as PX4 SITL runs it: pxh.

PX4's rules kept (mavlink_shell, mavlink_receiver, px4_daemon/pxh): only device 10
(SERIAL_CONTROL_DEV_SHELL) and messages without the REPLY flag are taken; the shell starts
on the first one; a message without RESPOND closes it again (its input is lost, as when PX4
tears the shell down); input is read character by character, echoed (characters <= 3
dropped), a newline runs the line and prints the prompt `pxh> `; there is no banner and no
prompt before the first input; output goes back as SERIAL_CONTROL with the REPLY flag, 70
bytes at most each, on the link that spoke last (this dialect's SERIAL_CONTROL has no
target fields); while the shell is open the vehicle's
console messages (its STATUSTEXTs) are copied into it, as PX4 copies its console.
"""
from __future__ import annotations

from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.px4.autopilot.shell_commands import SEVERITY_LEVEL, log_line, run_line

DEV_SHELL = M.SERIAL_CONTROL_DEV_SHELL
CHUNK = 70                                   # SERIAL_CONTROL's data
PROMPT = "pxh> "
MAX_LINE = 1024                              # a line longer than this is cut there
CHUNKS_PER_SEND = 32                         # per MAVLink tick: 2.2 kB, well under a UDP link's


class MavlinkShell:
    def __init__(self, ap):
        self.ap = ap
        self.open = False
        self._line = ""
        self._out = bytearray()
        self._link = None

    def handle(self, link, msg) -> None:
        if msg.device != DEV_SHELL or msg.flags & M.SERIAL_CONTROL_FLAG_REPLY:
            return
        self._link = link                        # the reply goes where the input came from
        if not msg.flags & M.SERIAL_CONTROL_FLAG_RESPOND:
            self.close()                         # PX4: written, then the shell is closed
            return
        self.open = True
        data = bytes(msg.data[:min(max(msg.count, 0), CHUNK)])
        for c in data.decode("latin-1"):
            if c == "\n":
                self.write("\n")
                line, self._line = self._line, ""
                self.write(run_line(self.ap, line))
                self.write(PROMPT)
            elif ord(c) > 3 and len(self._line) < MAX_LINE:
                self.write(c)                    # pxh echoes what it reads
                self._line += c

    def write(self, text: str) -> None:
        if self.open:
            self._out += text.encode("utf-8", "replace")

    def console(self, severity: int, text: str, module: str = "commander") -> None:
        """A console message (a STATUSTEXT's severity and text), shown while the shell is open."""
        if self.open:
            self.write(log_line(SEVERITY_LEVEL.get(severity, "INFO"), module, text))

    def close(self) -> None:
        self.open = False
        self._line = ""
        self._out.clear()

    def send(self) -> None:
        """At the MAVLink rate: what the shell printed, 70 bytes per SERIAL_CONTROL."""
        for _ in range(CHUNKS_PER_SEND):
            if not self._out or self._link is None:
                return
            chunk, self._out = bytes(self._out[:CHUNK]), self._out[CHUNK:]
            self._link.send(M.MAVLink_serial_control_message(
                DEV_SHELL, M.SERIAL_CONTROL_FLAG_REPLY, 0, 0, len(chunk),
                list(chunk.ljust(CHUNK, b"\0"))))
