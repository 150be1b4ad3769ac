"""The operator's commands typed at the terminal, as the page's buttons give them: `abort N`
lands vehicle N (RTL in the open), `abort` every vehicle still under mission control,
`start` arms a run that waits for it. Lines are read in a thread so the run never blocks on
the keyboard; a line that is not a command is answered with one line saying so."""
from __future__ import annotations

import queue
import threading

HELP = "commands: 'abort N' lands vehicle N, 'abort' lands every vehicle, 'start' arms (with --web-control)"


def parse(line: str, vehicles: int) -> dict | str:
    """The command of one typed line, or what is wrong with it."""
    words = line.lower().split()
    if words == ["start"]:
        return {"action": "start"}
    if words in (["abort"], ["abort", "all"]):
        return {"action": "abort_all"}
    if len(words) == 2 and words[0] == "abort" and words[1].isdigit():
        i = int(words[1])
        if i < vehicles:
            return {"action": "abort", "vehicle": i}
        return f"no vehicle {i} (vehicles 0-{vehicles - 1})"
    return f"not a command: {line.strip()!r}; {HELP}"


class TerminalCommands:
    def __init__(self, stream, vehicles: int, log=print):
        self.vehicles, self.log = vehicles, log
        self._queue: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        try:
            for line in stream:
                if line.strip():
                    self._queue.put(line)
        except (OSError, ValueError):           # the terminal went away: no more commands
            return

    def drain(self) -> list[dict]:
        out = []
        while True:
            try:
                line = self._queue.get_nowait()
            except queue.Empty:
                return out
            command = parse(line, self.vehicles)
            if isinstance(command, str):
                self.log(f"[gs] {command}")
            else:
                out.append(command)
