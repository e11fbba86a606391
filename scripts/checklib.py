"""What the Python cross-checks share: a pass/fail tally that prints the first failures, and a
candump -L log reader (classic `ID#DATA`, FD `ID##FDATA`, remote `ID#R`)."""


class Tally:
    """Counts checks; prints the first `shown_max` failures, then one line saying more exist."""

    def __init__(self, shown_max=30):
        self.passed = self.failed = self.shown = 0
        self.shown_max = shown_max

    def check(self, ok, what):
        if ok:
            self.passed += 1
        else:
            self.failed += 1
            if self.shown < self.shown_max:
                print("FAIL:", what)
            elif self.shown == self.shown_max:
                print("FAIL: ... (further failures not shown)")
            self.shown += 1
        return ok


def parse_candump(path):
    """Yield (line_no, time_s, frame_id, is_fd, data) of every frame of a candump -L log; data
    is None for a remote frame."""
    with open(path) as f:
        for no, line in enumerate(f, 1):
            parts = line.split()
            if len(parts) < 3 or "#" not in parts[2]:
                continue
            ident, _, rest = parts[2].partition("#")
            fd = rest.startswith("#")
            if fd:  # FD: one flags nibble, then data
                rest = rest[2:]
            time_s = float(parts[0].strip("()"))
            data = None if rest.startswith("R") else bytes.fromhex(rest)
            yield no, time_s, int(ident, 16), fd, data
