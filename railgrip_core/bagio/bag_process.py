"""A bag writer in a process of its own, fed through a pipe: a 1 kHz loop hands over bytes and never waits.

Why: writing a period into MCAP (records, zstd chunks, indexes, the file) is Python work per tick.  In a thread
of the node it holds the GIL that the loop thread needs to wake on time; in a process of its own it runs on the
other core and the loop only pays one non-blocking `os.write` of one frame per period (bench/RESULTS.md).

`RemoteBagWriter` has the interface of `mcap_writer.Ros2BagWriter` (add_topic, write, add_metadata, finish,
path, message_counts), so `recording.open_topics` and `recording.write_sample` drive it unchanged, plus
`write_period` (all messages of one publish period in one write).  The child (`python -m
railgrip_core.bagio.bag_process PATH`) owns the `Ros2BagWriter`; it writes exactly the bytes it was given, in the
order given, so a bag is the same as one written in process.

Lossless and never blocking: the pipe is non-blocking on the writing side; what the pipe does not take at once
waits in a backlog (bytes in this process) and goes with the next write.  Only `finish` waits (for the child to
drain the pipe and close the file).

Signals: the child ignores SIGINT and SIGTERM (a Ctrl-C reaches the whole process group) and finishes the file
when its input ends, i.e. when the parent calls `finish` or dies.  A SIGKILL of the node therefore still leaves
a finished bag; a SIGKILL of the child leaves a file whose complete chunks `railgrip_core.bagio.bag` recovers.

Wire format (little endian): frames `<IHq` (payload length [B], channel, log time [ns]) + payload.  Channel
0xFFFF is a control frame whose payload is JSON: {"op": "topic" | "metadata", ...}.  After a `topic` frame the
child answers one JSON line on its stdout (ok, or the error); at the end it writes one line with the counts.
Channel 0xFFFE is a period frame (`write_period`): n `<H`, the n channels `<nH`, the n payload sizes `<nI`, then
the n payloads back to back with the room of an MCAP Message record's head (31 zero bytes, `mcap_writer.GAP`)
before each, so that the child writes the heads into the frame and appends it to the chunk as it is.  The child keeps one records' layout per distinct (channels, sizes) head
(`Ros2BagWriter.period_layout`): a live run repeats a few heads, so a period costs a few calls, not a few per
message.  `period_frame` gives a period frame with its payloads zero, for a sender that builds its messages in
it (recording.PeriodEncoder) and hands it over with `write_frame`.  After a read that brought period frames the
child rests `_READ_PAUSE`, so the sender's writes of the next few periods wake no reader.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import signal
import struct
import subprocess
import sys
import threading
import time

from ..errors import RailgripError
from .mcap_writer import GAP, BagWriteError, Ros2BagWriter

_FRAME = struct.Struct("<IHq")
_CONTROL = 0xFFFF
_PERIOD = 0xFFFE
_COUNT = struct.Struct("<H")
_LOG_TIME, _LOG_TIME_AT = struct.Struct("<q"), 6  # a frame's log time and where it is in the frame
_PIPE_SIZE = 1 << 20  # [B] asked of the kernel (F_SETPIPE_SZ; capped by /proc/sys/fs/pipe-max-size)
# [s] the child rests after a read that brought period frames (and nothing to answer): what comes meanwhile
# waits in the pipe, so the sender's writes find no reader to wake (a wake-up per 1 kHz period cost the loop
# and the child CPU each time) and the child reads several periods at once
_READ_PAUSE = 0.005


class RemoteBagWriter:
    """A `Ros2BagWriter` at `path` running in a child process.  Thread-safe: the loop thread writes periods,
    the executor thread commands and diagnostics.  Raises OSError or BagWriteError if the file cannot be
    created (said by the child, before any message)."""

    def __init__(self, path, *, chunk_size: int = 256 * 1024, flush_interval_s: float = 0.5):
        self.path = os.fspath(path)
        self.message_counts: dict[str, int] = {}  # filled in by `finish` (the child counts)
        self.errors = 0  # messages the child could not write (each said on its stderr, the first five)
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self._backlog = bytearray()
        self._heads: dict[int, struct.Struct] = {}  # the head of a period frame of n messages
        self._finished = False
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "railgrip_core.bagio.bag_process", self.path, str(chunk_size), repr(flush_interval_s)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0)
        self._fd = self._proc.stdin.fileno()
        try:
            fcntl.fcntl(self._fd, fcntl.F_SETPIPE_SZ, _PIPE_SIZE)
        except OSError:  # a smaller pipe only means the backlog is used sooner
            pass
        os.set_blocking(self._fd, False)
        self._reply()  # the child has opened the file (or says why not)

    # --- the Ros2BagWriter interface --------------------------------------------------------------------------

    def add_topic(self, topic: str, msgtype: str, qos_profiles: str | None = None) -> None:
        """Declare a topic (waits for the child's answer: a bad type is an error here, as in process)."""
        with self._lock:
            self._control({"op": "topic", "topic": topic, "msgtype": msgtype, "qos": qos_profiles})
            self._reply()  # a repeat with another type is refused by the child, as by Ros2BagWriter
            self._channels.setdefault(topic, len(self._channels))

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Append one serialized message (never blocks)."""
        channel = self._channel(topic)
        with self._lock:
            self._backlog += _FRAME.pack(len(data), channel, log_time_ns)
            self._backlog += data
            self._send()

    def write_period(self, log_time_ns: int, channels, payloads, send: bool = True) -> None:
        """Several messages at one log time [ns] in one write: `channels[i]` (from `channel()`) gets
        `payloads[i]`, in that order.  `send` False: keep them in the backlog for the next write or `flush`
        (one pipe write, one wake-up of the child, fewer: a loop that writes again within its tick)."""
        n = len(payloads)
        head = self._head(n)
        body = GAP.join([b"", *payloads])
        frame = head.pack(head.size - _FRAME.size + len(body), _PERIOD, log_time_ns, n, *channels,
                          *map(len, payloads))
        with self._lock:
            self._backlog += frame
            self._backlog += body
            if send:
                self._send()

    def flush(self) -> None:
        """Hand the pipe what the backlog holds (never blocks)."""
        with self._lock:
            if self._backlog:
                self._send()

    def period_frame(self, channels, sizes) -> tuple[bytearray, list[int]]:
        """The frame `write_period` makes of payloads of these `sizes` [B] for `channels`, every payload zero
        and log time 0, and the offset of each payload in it: a caller that builds its messages in that frame
        (recording.PeriodEncoder) hands it over with `write_frame`."""
        n = len(sizes)
        head = self._head(n)
        body = sum(len(GAP) + size for size in sizes)
        frame = bytearray(head.pack(head.size - _FRAME.size + body, _PERIOD, 0, n, *channels, *sizes))
        offsets = []
        for size in sizes:
            offsets.append(len(frame) + len(GAP))
            frame += bytes(len(GAP) + size)
        return frame, offsets

    def write_frame(self, frame, log_time_ns: int) -> None:
        """A frame of `period_frame` (its payloads filled in) at log time [ns]: the bytes of `write_period`
        with the same payloads, in one copy."""
        _LOG_TIME.pack_into(frame, _LOG_TIME_AT, log_time_ns)
        with self._lock:
            self._backlog += frame
            self._send()

    def _head(self, n: int) -> struct.Struct:
        """The head of a period frame of n messages."""
        head = self._heads.get(n)
        if head is None:
            head = self._heads[n] = struct.Struct(f"<IHqH{n}H{n}I")
        return head

    def add_metadata(self, name: str, data) -> None:
        """A Metadata record, written by the child in stream order (a bad record is said on its stderr)."""
        with self._lock:
            self._control({"op": "metadata", "name": name, "data": dict(data)})
            self._send()

    def channel(self, topic: str) -> int:
        """The channel number of a declared topic, for `write_period`."""
        return self._channel(topic)

    def pending(self) -> int:
        """Bytes waiting in this process for the pipe (the child is behind when this grows)."""
        return len(self._backlog)

    def finish(self) -> None:
        """Hand over the backlog, end the child's input, wait until the file is finished (idempotent)."""
        with self._lock:
            if self._finished:
                return
            self._finished = True
            os.set_blocking(self._fd, True)
            try:
                if self._backlog:
                    os.write(self._fd, self._backlog)  # blocking: writes all of it
                    self._backlog.clear()
                self._proc.stdin.close()
            except BrokenPipeError:
                pass
        out = self._proc.stdout.read()
        self._proc.wait()
        for line in out.decode("utf-8", "replace").splitlines():
            try:
                report = json.loads(line)
            except ValueError:
                continue
            if "message_counts" in report:
                self.message_counts = report["message_counts"]
                self.errors = report["errors"]
        if self._proc.returncode != 0:
            raise BagWriteError(self.path, f"the bag writer process exited with status {self._proc.returncode}")

    def __enter__(self) -> RemoteBagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.finish()

    # --- plumbing ---------------------------------------------------------------------------------------------

    def _channel(self, topic: str) -> int:
        try:
            return self._channels[topic]
        except KeyError:
            raise BagWriteError(str(topic), f"unknown topic; add_topic() first (known: {sorted(self._channels)})") \
                from None

    def _control(self, op: dict) -> None:
        if self._finished:
            raise BagWriteError(str(op.get("topic") or op.get("name")), f"writer for {self.path} is already finished")
        data = json.dumps(op).encode("utf-8")
        self._backlog += _FRAME.pack(len(data), _CONTROL, 0) + data

    def _send(self) -> None:
        """Write as much of the backlog as the pipe takes now (called under the lock)."""
        if self._finished:
            raise BagWriteError(self.path, "writer is already finished")
        try:
            n = os.write(self._fd, self._backlog)
        except BlockingIOError:
            return
        except BrokenPipeError:
            raise BagWriteError(self.path, "the bag writer process is gone") from None
        del self._backlog[:n]

    def _reply(self) -> None:
        """Flush everything (blocking) and read the child's one-line answer; raise what it reports."""
        os.set_blocking(self._fd, True)
        try:
            if self._backlog:
                os.write(self._fd, self._backlog)
                self._backlog.clear()
        except BrokenPipeError:
            pass
        finally:
            os.set_blocking(self._fd, False)
        line = self._proc.stdout.readline()
        if not line:
            self._proc.wait()
            raise OSError(errno.EIO, f"the bag writer process for {self.path} exited ({self._proc.returncode})")
        answer = json.loads(line)
        if answer.get("ok"):
            return
        if answer.get("kind") == "os":
            raise OSError(answer.get("errno") or errno.EIO, answer["error"])
        raise BagWriteError(answer.get("topic") or self.path, answer["error"])


# --- the child ------------------------------------------------------------------------------------------------

def _answer(out, **fields) -> None:
    out.write((json.dumps(fields) + "\n").encode("utf-8"))
    out.flush()


def serve(path: str, source, out, *, chunk_size: int, flush_interval_s: float) -> None:
    """Read frames from the binary stream `source` until it ends and write them to a bag at `path`."""
    try:
        writer = Ros2BagWriter(path, chunk_size=chunk_size, flush_interval_s=flush_interval_s)
    except OSError as err:
        _answer(out, ok=False, kind="os", errno=err.errno, error=f"{err.strerror or err}")
        return
    except (RailgripError, ValueError) as err:
        _answer(out, ok=False, error=str(err))
        return
    _answer(out, ok=True)
    topics: list[str] = []
    errors = 0

    def report(text: str) -> None:
        nonlocal errors
        errors += 1
        if errors <= 5:
            print(f"bag {path}: {text}", file=sys.stderr, flush=True)

    layouts: dict[bytes, object] = {}  # heads of a run of period frames -> its records' layout

    def periods(frames: list[tuple[int, int]], log_time: int) -> None:
        """A run of period frames of one log time (each (start of its body, end)) in one `write_layout`: the
        sim hands over a period's state and then each axle's commands of the same sim time."""
        heads, spans = [], []
        for body, end in frames:
            (n,) = _COUNT.unpack_from(buf, body)
            start = body + 2 + 6 * n
            heads.append(bytes(buf[body:start]))
            spans.append((start, end))
        key = heads[0] if len(heads) == 1 else b"".join(heads)
        layout = layouts.get(key)
        if layout is None:
            channels, sizes = [], []
            for head in heads:
                n = len(head) // 6
                fields = struct.unpack_from(f"<{n}H{n}I", head, 2)
                channels += fields[:n]
                sizes += fields[n:]
            try:
                layout = writer.period_layout([topics[c] for c in channels], sizes)
            except (RailgripError, IndexError) as err:
                report(f"a period frame names an unknown channel ({err})")
                return
            layouts[key] = layout
        records = buf[spans[0][0]:spans[0][1]] if len(spans) == 1 else bytearray(
            b"".join([buf[a:b] for a, b in spans]))
        if len(records) != layout.size:
            report(f"period frames of {len(records)} bytes of records, their heads say {layout.size}")
            return
        try:
            writer.write_layout(layout, log_time, records)
        except (RailgripError, ValueError) as err:
            report(str(err))

    buf = bytearray()
    pos = 0
    rest = asked = False  # the last read brought period frames; a frame the sender waits to have answered
    while True:
        if rest and not asked:
            time.sleep(_READ_PAUSE)
        chunk = source.read1(1 << 20) if hasattr(source, "read1") else source.read(1 << 20)
        if not chunk:
            break
        buf += chunk
        rest = asked = False
        while len(buf) - pos >= _FRAME.size:
            size, channel, log_time = _FRAME.unpack_from(buf, pos)
            end = pos + _FRAME.size + size
            if end > len(buf):
                break
            if channel == _PERIOD:  # and the complete period frames of the same log time after it
                frames = [(pos + _FRAME.size, end)]
                pos = end
                while len(buf) - pos >= _FRAME.size:
                    size, channel, t = _FRAME.unpack_from(buf, pos)
                    end = pos + _FRAME.size + size
                    if channel != _PERIOD or t != log_time or end > len(buf):
                        break
                    frames.append((pos + _FRAME.size, end))
                    pos = end
                periods(frames, log_time)
                rest = True
                continue
            data = bytes(buf[pos + _FRAME.size:end])
            pos = end
            if channel != _CONTROL:
                try:
                    writer.write(topics[channel], log_time, data)
                except (RailgripError, ValueError, IndexError) as err:
                    report(str(err))
                continue
            op = json.loads(data)
            if op["op"] == "topic":
                asked = True
                try:
                    writer.add_topic(op["topic"], op["msgtype"], op["qos"])
                except (RailgripError, ValueError, LookupError) as err:
                    _answer(out, ok=False, topic=op["topic"], error=str(err))
                    continue
                if op["topic"] not in topics:
                    topics.append(op["topic"])
                _answer(out, ok=True)
            else:
                try:
                    writer.add_metadata(op["name"], op["data"])
                except (RailgripError, ValueError) as err:
                    report(str(err))
        del buf[:pos]
        pos = 0
    writer.finish()
    _answer(out, message_counts=writer.message_counts, errors=errors)


def main(argv: list[str]) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when the bag ends (see the module doc)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    path, chunk_size, flush_interval = argv
    serve(path, sys.stdin.buffer, sys.stdout.buffer, chunk_size=int(chunk_size), flush_interval_s=float(flush_interval))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
