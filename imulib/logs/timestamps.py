"""A log's time column: ``millis()``/``micros()`` wraps unwrapped, out-of-sequence samples and
time breaks found (and, in lenient mode, dropped or placed), a block of steps at a time.
"""

from __future__ import annotations

import numpy as np

from ..intervals import Intervals
from ..sampling import GAP_FACTOR, JUMP_FACTOR
from .formats import _TIME_UNITS

#: Arduino ``millis()`` is an unsigned 32-bit counter: it wraps after 2³² ms ≈ 49.7 days.
MILLIS_WRAP_MS = 2**32

#: Arduino ``micros()`` is an unsigned 32-bit counter too: it wraps after 2³² µs ≈ 71.6 min.
MICROS_WRAP_US = 2**32


# Counter widths (in the column's own unit) and clock resolutions (s) of the time columns.
_COUNTER_WIDTH = {"t_ms": MILLIS_WRAP_MS, "t_us": MICROS_WRAP_US}
_RESOLUTION_S = {"t_ms": 1e-3, "t_us": 1e-6}


class _Timestamps:
    """Unwrap counter overflows and sort out timestamps that are out of sequence."""

    def __init__(self, t_raw, name, line_numbers, rate_hz):
        self.name, self.lines = name, line_numbers
        self.per_second = _TIME_UNITS[name]
        self.width = _COUNTER_WIDTH.get(name)
        self.t = t = np.asarray(t_raw, dtype=np.float64)  # unwrapped and converted in place
        if rate_hz is not None:
            self.nominal = self.per_second / rate_hz
        else:  # the median of at most ~100,000 evenly spread steps (as describe_sampling's)
            k = t.size // 100_000 + 1
            sample = t[1:][::k] - t[:-1][::k]
            forward = sample[sample > 0]
            self.nominal = float(np.median(forward)) if forward.size else 1.0
        # Samples faster than the clock ticks repeat its value: that is data, not an error.
        self.repeats_ok = self.width is not None and self.nominal <= 1.0
        self.limit = GAP_FACTOR * max(self.nominal, 1.0 if self.width else 0.0)
        # A forward jump no gap of this clock can make: past the counter's range (the counter
        # would have wrapped), or JUMP_FACTOR times the span the record's samples cover.
        self.span = t.size * max(self.nominal, 1.0 if self.width else 0.0)
        self.jump = min(JUMP_FACTOR * self.span, self.width or np.inf)
        self.dropped = []  # indices of the samples out of sequence (sorted)
        self.wraps, self.bad, self.breaks = [], [], []

    def _unusual_steps(self, limit, block=1 << 18, first_only=False):
        """Sorted indices ``i`` whose step ``t[i] - t[i - 1]`` is not ahead or exceeds ``limit``
        (a block of steps at a time: no mask or array of the record's length)."""
        found = []
        for s, step in Intervals.of_times(self.t).blocks(block):
            ok = step > 0
            if self.repeats_ok:
                ok |= step == 0
            ok &= step <= limit
            found.append(s + 1 + np.flatnonzero(~ok))
            if first_only and found[-1].size:
                break
        return np.concatenate(found) if found else np.zeros(0, dtype=np.intp)

    def _ahead(self, step):
        return step > 0 or (step == 0 and self.repeats_ok)

    def check(self):
        t, n = self.t, self.t.size
        if not self._unusual_steps(self.jump, first_only=True).size:
            t /= self.per_second
            self.t_s = t
            return self
        # The samples whose step needs a closer look (any other step is ordinary: ahead, and
        # not a gap or a spike).
        look = self._unusual_steps(self.limit)
        out = t  # in place: sample i is written only after t[i] and t[i + 1] were read
        offset, last = 0.0, t[0]  # offset: added by the wraps and breaks so far
        i, kept = 1, True  # kept: sample i - 1 was accepted (last = t[i - 1] + offset)
        while i < n:
            k = int(np.searchsorted(look, i))
            if kept and (k == look.size or look[k] != i):  # ordinary steps, accepted as they are
                j = int(look[k]) if k < look.size else n
                out[i:j] = t[i:j] + offset
                last, i = out[j - 1], j
                continue
            v = t[i] + offset
            d = v - last
            nxt = t[i + 1] + offset if i + 1 < n else None
            kept = True
            if self._ahead(d):
                # A forward spike: the next line returns to the sequence before this one.
                if (
                    d > self.limit
                    and nxt is not None
                    and nxt < v
                    and self._ahead(nxt - last)
                    and (nxt - last <= 2 * self.limit)
                ):
                    kept = self._out_of_sequence(i, f"timestamp {_num(t[i])} jumps ahead by "
                                                    f"{d / self.per_second:.6g} s and the next "
                                                    f"line comes back to {_num(t[i + 1])}: out "
                                                    "of sequence")  # fmt: skip
                elif d > self.jump:
                    offset, last = self._break(out, i, v, last, offset, (
                        f"timestamp {_num(t[i])} jumps ahead by {d / self.per_second:.6g} s, "
                        f"{self._jump_reason(d)}: not a gap of this clock"))  # fmt: skip
                else:
                    out[i] = last = v
            elif (
                self.width is not None
                and d + self.width <= self.limit
                and (self._ahead(d + self.width))
            ):
                offset += self.width
                out[i] = last = v + self.width
                self.wraps.append(int(self.lines[i]))
            else:
                what = "repeated" if d == 0 else "decreasing"
                reason = f"{what} timestamp {_num(t[i])} after {_num(last - offset)}"
                if self.width is not None and d < 0:
                    reason += " (not a counter wrap, which drops by about 2^32)"
                if nxt is not None and self._ahead(nxt - last):
                    kept = self._out_of_sequence(i, reason)
                else:
                    # The clock carries on from the new value (a reset?).
                    offset, last = self._break(out, i, v, last, offset,
                                               f"{reason}, and the clock carries on from there "
                                               "(reset?)")  # fmt: skip
            i += 1
        out /= self.per_second
        self.t_s = out
        return self

    def _jump_reason(self, d):
        unit = self.name.removeprefix("t_")
        if self.width is not None and d > self.width:
            days = self.width / self.per_second / 86400
            return (f"more than the counter's range (2^32 {unit}, {days:.3g} days: the counter "
                    "would have wrapped)")  # fmt: skip
        return (f"more than {JUMP_FACTOR:g} times the {self.t.size} samples' span "
                f"({self.span / self.per_second:.6g} s)")  # fmt: skip

    def _break(self, out, i, v, last, offset, reason):
        """A time break of unknown length at sample i: the next segment is placed one nominal
        interval later (reported); returns the new (offset, last)."""
        placed = last + self.nominal
        out[i] = placed
        self.breaks.append({
            "line": int(self.lines[i]), "t_s": float(placed / self.per_second),
            "reason": f"{reason}: a time break of unknown length; the next segment is placed "
                      "one nominal interval later",
        })  # fmt: skip
        return offset + placed - v, placed

    def _out_of_sequence(self, i, reason):
        """Drop sample i (reported); returns False: it is not kept."""
        self.dropped.append(i)
        self.bad.append((int(self.lines[i]), reason))
        return False


def _num(x):
    """A timestamp as it was written: integers without a decimal point."""
    x = float(x)
    return str(int(x)) if x.is_integer() and abs(x) < 2**63 else repr(x)
